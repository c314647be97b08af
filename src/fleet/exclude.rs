//! Vehicles a fleet table lists that the models here must not take: the
//! `[fleet] exclude` table (e.g. `data/fleet/hybrid_models.csv`, hybrids the
//! EPA list names only by their model). A vehicle whose first row's make,
//! model (a prefix, without case) and, where the line gives one,
//! displacement match a line is refused with the line's reason.
//!
//! ```toml
//! [fleet.exclude]
//! table = "../data/fleet/hybrid_models.csv"
//! make = "Represented Test Veh Make"
//! model = "Represented Test Veh Model"
//! displacement_l = "Test Veh Displacement (L)"    # optional
//! ```
//!
//! The table: a header `make,model,displacement_l,reason,source`, then one
//! line per model; `#` lines are comments; `displacement_l` may be empty
//! (any), `reason` and `source` must not be.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::io::csv_table::rule_table;

/// `[fleet.exclude]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ExcludeSpec {
    /// The table, relative to the pipeline file.
    pub table: String,
    /// The fleet table's columns compared with the table's.
    pub make: String,
    pub model: String,
    #[serde(default)]
    pub displacement_l: Option<String>,
}

impl ExcludeSpec {
    pub fn columns(&self) -> Vec<&str> {
        let mut c = vec![self.make.as_str(), self.model.as_str()];
        if let Some(d) = &self.displacement_l {
            c.push(d);
        }
        c
    }
}

/// The columns of the table, in order.
pub const COLUMNS: [&str; 5] = ["make", "model", "displacement_l", "reason", "source"];

/// Tolerance on the displacement, L.
const DISPLACEMENT_TOLERANCE_L: f64 = 0.06;

/// One line of the table.
#[derive(Debug, Clone, PartialEq)]
pub struct ExcludeRule {
    pub make: String,
    pub model: String,
    pub displacement_l: Option<f64>,
    pub reason: String,
    pub source: String,
    pub line: usize,
}

/// The table.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct ExcludeTable {
    pub path: PathBuf,
    pub rules: Vec<ExcludeRule>,
}

impl ExcludeTable {
    /// Parses the table; errors name the file and line.
    pub fn parse(text: &str, path: &Path) -> Result<ExcludeTable> {
        let mut rules = Vec::new();
        for (line, c) in rule_table(text, path, &COLUMNS, "models")? {
            if c[0].is_empty() || c[1].is_empty() || c[3].is_empty() || c[4].is_empty() {
                return Err(Error::line(
                    path,
                    line,
                    "columns `make`, `model`, `reason` and `source` must not be empty",
                ));
            }
            let displacement_l = if c[2].is_empty() {
                None
            } else {
                match c[2].parse::<f64>() {
                    Ok(v) if v > 0.0 && v.is_finite() => Some(v),
                    _ => {
                        return Err(Error::line(
                            path,
                            line,
                            format!(
                            "column `displacement_l`: expected a number > 0 or nothing, found `{}`",
                            c[2]
                        ),
                        ))
                    }
                }
            };
            rules.push(ExcludeRule {
                make: c[0].clone(),
                model: c[1].clone(),
                displacement_l,
                reason: c[3].clone(),
                source: c[4].clone(),
                line,
            });
        }
        Ok(ExcludeTable {
            path: path.to_path_buf(),
            rules,
        })
    }

    /// The first line matching a row's make, model and displacement.
    pub fn find(
        &self,
        make: &str,
        model: &str,
        displacement_l: Option<f64>,
    ) -> Option<&ExcludeRule> {
        let model = model.trim().to_ascii_lowercase();
        self.rules.iter().find(|r| {
            r.make.eq_ignore_ascii_case(make.trim())
                && model.starts_with(&r.model.to_ascii_lowercase())
                && match (r.displacement_l, displacement_l) {
                    (Some(want), Some(got)) => (want - got).abs() <= DISPLACEMENT_TOLERANCE_L,
                    (Some(_), None) => false,
                    (None, _) => true,
                }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_matching_line_refuses_and_malformed_tables_name_the_line() {
        let t = ExcludeTable::parse(
            "make,model,displacement_l,reason,source\n# c\nTOYOTA,SIENNA,,hybrid,toyota.com\nFord,Escape FHEV,2.5,hybrid,ford.com\n",
            Path::new("h.csv"),
        )
        .unwrap();
        assert_eq!(t.find("toyota", "Sienna AWD", Some(2.487)).unwrap().line, 3);
        assert!(t.find("Ford", "Escape FHEV", Some(1.5)).is_none());
        assert_eq!(
            t.find("FORD", "escape fhev awd", Some(2.488)).unwrap().line,
            4
        );
        assert!(t.find("TOYOTA", "CAMRY", Some(2.5)).is_none());
        let e = ExcludeTable::parse(
            "make,model,displacement_l,reason,source\nA,B,,,x\n",
            Path::new("h.csv"),
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("h.csv:2") && e.contains("reason"), "{e}");
        let e = ExcludeTable::parse("make,model\n", Path::new("h.csv"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("h.csv:1") && e.contains("header"), "{e}");
    }
}
