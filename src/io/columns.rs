//! The one way a table is assembled: a list of named columns, each with its
//! unit, whether it may hold nulls, and its values. A stage pushes its
//! columns in order and writes them; the Arrow schema, the record batch and
//! the `units` metadata all come from the same list, so a column's name,
//! type and unit cannot drift apart (`simulate::trace` does the same for the
//! trace with one macro).
//!
//! ```
//! use ptverify::io::columns::Columns;
//! let mut c = Columns::new();
//! c.str("signal", "-", ["fuel", "soc"]);
//! c.f64_or_null("nccp", "-", [Some(0.98), None]);
//! let batch = c.batch().unwrap();
//! assert_eq!(batch.num_rows(), 2);
//! assert_eq!(c.units(), vec![("signal", "-"), ("nccp", "-")]);
//! ```

use std::path::Path;
use std::sync::Arc;

use arrow::array::{
    ArrayRef, BooleanArray, Float64Array, Int32Array, Int64Array, RecordBatch, StringArray,
    UInt64Array,
};
use arrow::datatypes::{Field, Schema};

use crate::error::{Error, Result};
use crate::io::parquet::{standard_metadata, write_table, Metadata};

/// Named columns with units, in order.
#[derive(Debug, Clone, Default)]
pub struct Columns {
    fields: Vec<Field>,
    arrays: Vec<ArrayRef>,
    units: Vec<String>,
}

impl Columns {
    pub fn new() -> Columns {
        Columns::default()
    }

    /// A column of any Arrow array; `nullable` as the schema says it.
    pub fn push(&mut self, name: &str, unit: &str, nullable: bool, values: ArrayRef) -> &mut Self {
        self.fields
            .push(Field::new(name, values.data_type().clone(), nullable));
        self.arrays.push(values);
        self.units.push(unit.to_string());
        self
    }

    pub fn f64(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = f64>,
    ) -> &mut Self {
        let a = Float64Array::from(values.into_iter().collect::<Vec<f64>>());
        self.push(name, unit, false, Arc::new(a))
    }

    pub fn f64_or_null(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = Option<f64>>,
    ) -> &mut Self {
        let a = Float64Array::from(values.into_iter().collect::<Vec<Option<f64>>>());
        self.push(name, unit, true, Arc::new(a))
    }

    pub fn i64(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = i64>,
    ) -> &mut Self {
        let a = Int64Array::from(values.into_iter().collect::<Vec<i64>>());
        self.push(name, unit, false, Arc::new(a))
    }

    pub fn i64_or_null(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = Option<i64>>,
    ) -> &mut Self {
        let a = Int64Array::from(values.into_iter().collect::<Vec<Option<i64>>>());
        self.push(name, unit, true, Arc::new(a))
    }

    pub fn i32(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = i32>,
    ) -> &mut Self {
        let a = Int32Array::from(values.into_iter().collect::<Vec<i32>>());
        self.push(name, unit, false, Arc::new(a))
    }

    pub fn u64(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = u64>,
    ) -> &mut Self {
        let a = UInt64Array::from(values.into_iter().collect::<Vec<u64>>());
        self.push(name, unit, false, Arc::new(a))
    }

    pub fn bool(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = bool>,
    ) -> &mut Self {
        let a = BooleanArray::from(values.into_iter().collect::<Vec<bool>>());
        self.push(name, unit, false, Arc::new(a))
    }

    pub fn str<S: AsRef<str>>(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = S>,
    ) -> &mut Self {
        let a = StringArray::from_iter_values(values);
        self.push(name, unit, false, Arc::new(a))
    }

    pub fn str_or_null<S: AsRef<str>>(
        &mut self,
        name: &str,
        unit: &str,
        values: impl IntoIterator<Item = Option<S>>,
    ) -> &mut Self {
        let a: StringArray = values.into_iter().collect();
        self.push(name, unit, true, Arc::new(a))
    }

    /// The column names, in order.
    pub fn names(&self) -> Vec<&str> {
        self.fields.iter().map(|f| f.name().as_str()).collect()
    }

    /// `(column, unit)` pairs, in order (the `units` metadata).
    pub fn units(&self) -> Vec<(&str, &str)> {
        self.fields
            .iter()
            .zip(&self.units)
            .map(|(f, u)| (f.name().as_str(), u.as_str()))
            .collect()
    }

    /// The record batch of the columns (they must all have one length; a
    /// name given twice is refused).
    pub fn batch(&self) -> Result<RecordBatch> {
        for (i, f) in self.fields.iter().enumerate() {
            if self.fields[..i].iter().any(|g| g.name() == f.name()) {
                return Err(Error::invalid(
                    "building a table",
                    format!("column `{}` given twice", f.name()),
                ));
            }
        }
        let schema = Arc::new(Schema::new(self.fields.clone()));
        RecordBatch::try_new(schema, self.arrays.clone())
            .map_err(|e| Error::invalid("building a table", e.to_string()))
    }

    /// Writes the table to `path` (atomically) with the standard metadata:
    /// the version, the units and `extra`.
    pub fn write(&self, path: &Path, extra: Metadata) -> Result<()> {
        self.write_with_metadata(path, standard_metadata(&self.units(), extra))
    }

    /// Writes the table with metadata of the caller's making (which should
    /// hold [`Columns::units`]).
    pub fn write_with_metadata(&self, path: &Path, metadata: Metadata) -> Result<()> {
        write_table(path, &self.batch()?, metadata)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use arrow::datatypes::DataType;

    #[test]
    fn the_schema_batch_and_units_come_from_one_list() {
        let mut c = Columns::new();
        c.f64("t_s", "s", [0.0, 1.0])
            .i32("repeat", "-", [0, 0])
            .str_or_null("note", "-", [Some("a"), None])
            .bool("pass", "-", [true, false]);
        let b = c.batch().unwrap();
        let s = b.schema();
        let fields: Vec<(&str, &DataType, bool)> = s
            .fields()
            .iter()
            .map(|f| (f.name().as_str(), f.data_type(), f.is_nullable()))
            .collect();
        assert_eq!(
            fields,
            vec![
                ("t_s", &DataType::Float64, false),
                ("repeat", &DataType::Int32, false),
                ("note", &DataType::Utf8, true),
                ("pass", &DataType::Boolean, false),
            ]
        );
        assert_eq!(b.column(2).null_count(), 1);
        assert_eq!(c.names(), vec!["t_s", "repeat", "note", "pass"]);
        assert_eq!(c.units()[0], ("t_s", "s"));
    }

    #[test]
    fn unequal_lengths_and_a_doubled_name_are_refused() {
        let mut c = Columns::new();
        c.f64("a", "-", [1.0]).f64("b", "-", [1.0, 2.0]);
        assert!(c.batch().is_err());
        let mut c = Columns::new();
        c.f64("a", "-", [1.0]).f64("a", "-", [2.0]);
        let e = c.batch().unwrap_err().to_string();
        assert!(e.contains("`a` given twice"), "{e}");
    }

    #[test]
    fn a_written_table_reads_back_with_its_units() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("t.parquet");
        let mut c = Columns::new();
        c.f64("x_m", "m", [1.5, 2.5]).u64("n", "-", [3, 4]);
        c.write(&path, vec![("k".into(), "v".into())]).unwrap();
        let md = crate::io::parquet::read_metadata(&path).unwrap();
        let units = md.iter().find(|(k, _)| k == "units").unwrap();
        assert_eq!(units.1, r#"{"n":"-","x_m":"m"}"#);
        assert!(md.iter().any(|(k, v)| k == "k" && v == "v"));
        let df = crate::io::frame::read_parquet(&path).unwrap();
        assert_eq!(
            crate::io::frame::f64_column(&df, "x_m", &path).unwrap(),
            vec![1.5, 2.5]
        );
    }
}
