//! Reading the sweep database: a folder of shard files
//! `DIR/steps/part-KKKKK-of-NNNNN.parquet`, one dataset with one row per (run,
//! step), plus `DIR/manifest.json` and `DIR/runs.parquet` (see
//! `sweep::database` for the layout).
//!
//! [`Database::open`] lists the shards and checks that none is missing (every
//! K of 0..N present, N as the file names and the manifest's `shard_count`
//! say); [`Database::read`] loads chosen columns of every shard as `f64`
//! columns, reading only those columns of each shard (polars' Parquet
//! reader, shard by shard: the lazy engine is not built, see docs/dev/build.md).
//!
//! Only files named `part-KKKKK-of-NNNNN.parquet` are shards: the hidden
//! temporary files of a running sweep, `runs.parquet` and `runs/` are not.
//! A folder of the old layout (the parts directly in `DIR`, beside
//! `manifest.json`) is refused with a message to rebuild it with
//! `ptverify sweep --force`.

use std::path::{Path, PathBuf};

use polars::prelude::{DataFrame, DataType, ParquetReader, Schema, SchemaExt, SerReader};

use crate::error::{Error, Result};
use crate::io::hash::combined_hash;
use crate::regression::NamedValues;
use crate::vehicle::SCALE_FACTORS;

/// A database folder whose shards are all present.
#[derive(Debug, Clone)]
pub struct Database {
    pub dir: PathBuf,
    /// The shard files, in shard order.
    pub shards: Vec<PathBuf>,
    pub shard_count: usize,
    /// `manifest.json`, when the folder has one.
    pub manifest: Option<serde_json::Value>,
    /// Column names and polars types, in table order.
    pub columns: Vec<(String, DataType)>,
    /// Hash of the manifest's text and the shards' names and sizes: changes
    /// whenever the database does (the stages' skip logic uses it).
    pub fingerprint: String,
}

/// Columns read from a database, column-major.
#[derive(Debug, Clone)]
pub struct Columns {
    pub names: Vec<String>,
    pub data: Vec<Vec<f64>>,
}

impl Columns {
    pub fn n_rows(&self) -> usize {
        self.data.first().map_or(0, |c| c.len())
    }

    /// The column called `name`.
    pub fn get(&self, name: &str) -> Option<&[f64]> {
        self.names
            .iter()
            .position(|n| n == name)
            .map(|i| self.data[i].as_slice())
    }
}

/// `part-KKKKK-of-NNNNN.parquet` → `(K, N)`.
pub fn parse_shard_name(name: &str) -> Option<(usize, usize)> {
    let rest = name.strip_prefix("part-")?.strip_suffix(".parquet")?;
    let (k, n) = rest.split_once("-of-")?;
    if k.len() != 5 || n.len() != 5 || !(k.bytes().chain(n.bytes()).all(|b| b.is_ascii_digit())) {
        return None;
    }
    let (k, n) = (k.parse().ok()?, n.parse().ok()?);
    (k < n).then_some((k, n))
}

/// `part-KKKKK-of-NNNNN.parquet`.
pub fn shard_name(k: usize, n: usize) -> String {
    format!("part-{k:05}-of-{n:05}.parquet")
}

fn list(items: &[usize]) -> String {
    const SHOWN: usize = 12;
    let mut s: Vec<String> = items.iter().take(SHOWN).map(|k| k.to_string()).collect();
    if items.len() > SHOWN {
        s.push(format!("… ({} in all)", items.len()));
    }
    s.join(", ")
}

impl Database {
    /// Lists and checks the shards of `dir` and reads their schema.
    pub fn open(dir: &Path) -> Result<Database> {
        if !dir.is_dir() {
            return Err(Error::file(
                dir,
                "no such database folder; build it with `ptverify sweep --pipeline FILE --out DIR`",
            ));
        }
        let legacy = crate::sweep::database::Layout::new(dir).legacy_files();
        if !legacy.is_empty() {
            return Err(crate::sweep::database::legacy_layout_error(dir, &legacy));
        }
        let manifest_path = dir.join(crate::sweep::database::MANIFEST_NAME);
        let manifest_text = match std::fs::read_to_string(&manifest_path) {
            Ok(t) => Some(t),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => None,
            Err(e) => return Err(Error::io(format!("reading {}", manifest_path.display()), e)),
        };
        let manifest = match &manifest_text {
            Some(t) => Some(
                serde_json::from_str::<serde_json::Value>(t)
                    .map_err(|e| Error::file(&manifest_path, format!("not valid JSON: {e}")))?,
            ),
            None => None,
        };

        let mut found: Vec<(usize, usize, PathBuf, u64)> = Vec::new();
        let steps = dir.join(crate::sweep::database::STEPS_DIR_NAME);
        let entries = match std::fs::read_dir(&steps) {
            Ok(e) => e.collect::<Vec<_>>(),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => Vec::new(),
            Err(e) => return Err(Error::io(format!("listing {}", steps.display()), e)),
        };
        for entry in entries {
            let entry = entry.map_err(|e| Error::io(format!("listing {}", steps.display()), e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some((k, n)) = parse_shard_name(&name) {
                let len = entry.metadata().map(|m| m.len()).unwrap_or(0);
                found.push((k, n, entry.path(), len));
            }
        }
        found.sort_by_key(|f| f.0);

        let manifest_count = manifest
            .as_ref()
            .and_then(|m| m.get("shard_count"))
            .and_then(|v| v.as_u64())
            .map(|v| v as usize);
        if found.is_empty() {
            let hint = match manifest_count {
                Some(n) => format!("the manifest names {n} shard(s) but none is there"),
                None => "not a ptverify database".to_string(),
            };
            return Err(Error::file(
                dir,
                format!(
                    "empty database: no steps/part-KKKKK-of-NNNNN.parquet shard files ({hint}); \
                     build it with `ptverify sweep --pipeline FILE --out DIR`"
                ),
            ));
        }
        let counts: std::collections::BTreeSet<usize> = found.iter().map(|f| f.1).collect();
        if counts.len() > 1 {
            return Err(Error::file(
                dir,
                format!(
                    "shard files of different splits in one folder (of {:?}); \
                     a database folder holds one sweep",
                    counts
                ),
            ));
        }
        let shard_count = found[0].1;
        if let Some(m) = manifest_count {
            if m != shard_count {
                return Err(Error::file(
                    dir,
                    format!("manifest.json says {m} shards, the shard files say {shard_count}"),
                ));
            }
        }
        let missing: Vec<usize> = (0..shard_count)
            .filter(|k| found.binary_search_by_key(k, |f| f.0).is_err())
            .collect();
        if !missing.is_empty() {
            return Err(Error::file(
                dir,
                format!(
                    "the database is missing {} of its {shard_count} shards (shard {}); \
                     finish the sweep (`ptverify sweep` skips the shards already done)",
                    missing.len(),
                    list(&missing)
                ),
            ));
        }

        // Every part is the one the sweep wrote (its recorded SHA-256).
        let layout = crate::sweep::database::Layout::new(dir);
        for (k, n, _, _) in &found {
            let shard = crate::sweep::ShardSpec::new(*k, *n)?;
            crate::sweep::database::verify_part(&layout, shard)?;
        }

        // The database's identity: the sweep's configuration hash (what was
        // simulated), not the manifest's text, which also records provenance
        // such as the pipeline file's hash that changes with unrelated edits.
        let identity = manifest
            .as_ref()
            .and_then(|m| m.get("config_hash"))
            .and_then(|h| h.as_str())
            .map(|h| h.to_string())
            .unwrap_or_else(|| manifest_text.clone().unwrap_or_default());
        let mut parts: Vec<(String, Vec<u8>)> = vec![("config_hash".into(), identity.into_bytes())];
        for (_, _, p, len) in &found {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            parts.push((name, len.to_le_bytes().to_vec()));
        }
        let fingerprint = combined_hash(parts.iter().map(|(l, b)| (l.as_str(), b.as_slice())));

        let shards: Vec<PathBuf> = found.into_iter().map(|f| f.2).collect();
        let mut db = Database {
            dir: dir.to_path_buf(),
            shards,
            shard_count,
            manifest,
            columns: Vec::new(),
            fingerprint,
        };
        let schema = db.schema()?;
        db.columns = schema
            .iter()
            .map(|(n, t)| (n.to_string(), t.clone()))
            .collect();
        Ok(db)
    }

    fn reader(&self, shard: &Path) -> Result<ParquetReader<std::fs::File>> {
        let file = std::fs::File::open(shard)
            .map_err(|e| Error::io(format!("opening {}", shard.display()), e))?;
        Ok(ParquetReader::new(file))
    }

    /// The first shard's schema; every shard must have the same one (checked
    /// when columns are read).
    fn schema(&self) -> Result<Schema> {
        let Some(first) = self.shards.first() else {
            return Ok(Schema::default());
        };
        let arrow = self
            .reader(first)?
            .schema()
            .map_err(|e| Error::file(first, format!("cannot read the shards' schema: {e}")))?;
        Ok(Schema::from_arrow_schema(&arrow))
    }

    /// `names` of every shard, in shard order, as one table.
    fn read_frame<S: AsRef<str>>(&self, names: &[S]) -> Result<DataFrame> {
        let names: Vec<String> = names.iter().map(|n| n.as_ref().to_string()).collect();
        let mut all: Option<DataFrame> = None;
        for shard in &self.shards {
            let df = self
                .reader(shard)?
                .with_columns(Some(names.clone()))
                .finish()
                .map_err(|e| Error::file(shard, format!("reading the shard: {e}")))?;
            match all.as_mut() {
                None => all = Some(df),
                Some(a) => {
                    a.vstack_mut(&df).map_err(|e| {
                        Error::file(
                            shard,
                            format!("its columns differ from the first shard's: {e}"),
                        )
                    })?;
                }
            }
        }
        Ok(all.unwrap_or_default())
    }

    pub fn column_names(&self) -> impl Iterator<Item = &str> {
        self.columns.iter().map(|(n, _)| n.as_str())
    }

    pub fn has_column(&self, name: &str) -> bool {
        self.column_names().any(|n| n == name)
    }

    /// The manifest's `config_hash`, if any.
    pub fn config_hash(&self) -> Option<&str> {
        self.manifest.as_ref()?.get("config_hash")?.as_str()
    }

    /// The factor columns: the manifest's `factor_names` when it lists them,
    /// otherwise the columns named as a scale factor or a dotted vehicle key.
    pub fn factor_names(&self) -> Vec<String> {
        let listed = self
            .manifest
            .as_ref()
            .and_then(|m| m.get("factor_names"))
            .and_then(|v| v.as_array());
        match listed {
            Some(a) => a
                .iter()
                .filter_map(|v| v.as_str())
                .filter(|n| self.has_column(n))
                .map(String::from)
                .collect(),
            None => self
                .column_names()
                .filter(|n| SCALE_FACTORS.contains(n) || n.contains('.'))
                .map(String::from)
                .collect(),
        }
    }

    /// Checks that every name is a numeric column; the error lists the
    /// columns there are.
    pub fn check_columns<S: AsRef<str>>(&self, names: &[S], what: &str) -> Result<()> {
        let missing: Vec<&str> = names
            .iter()
            .map(|n| n.as_ref())
            .filter(|n| !self.has_column(n))
            .collect();
        if !missing.is_empty() {
            let available: Vec<&str> = self.column_names().collect();
            return Err(Error::file(
                &self.dir,
                format!(
                    "{what} {} not in the database; its columns are: {}",
                    missing
                        .iter()
                        .map(|m| format!("`{m}`"))
                        .collect::<Vec<_>>()
                        .join(", "),
                    available.join(", ")
                ),
            ));
        }
        for n in names {
            let n = n.as_ref();
            let t = &self.columns.iter().find(|(c, _)| c == n).unwrap().1;
            if !(t.is_primitive_numeric() || t.is_bool()) {
                return Err(Error::column(
                    &self.dir,
                    n,
                    format!("{what} must be numeric, this column holds {t}"),
                ));
            }
        }
        Ok(())
    }

    /// Reads `names` from every shard as `f64` columns. Errors: a name that
    /// is not a numeric column, null values, an empty database.
    pub fn read<S: AsRef<str>>(&self, names: &[S]) -> Result<Columns> {
        self.check_columns(names, "column")?;
        let df = self.read_frame(names)?;
        if df.height() == 0 {
            return Err(Error::file(
                &self.dir,
                "empty database: its shards hold no rows",
            ));
        }
        let mut data = Vec::with_capacity(names.len());
        for n in names {
            let n = n.as_ref();
            let c = df
                .column(n)
                .and_then(|c| c.cast(&DataType::Float64))
                .map_err(|e| Error::column(&self.dir, n, format!("cannot read as numbers: {e}")))?;
            if c.null_count() > 0 {
                return Err(Error::column(
                    &self.dir,
                    n,
                    format!("{} of {} values are null", c.null_count(), c.len()),
                ));
            }
            let ca = c
                .f64()
                .map_err(|e| Error::column(&self.dir, n, format!("cannot read as numbers: {e}")))?;
            let mut v = Vec::with_capacity(ca.len());
            for arr in ca.downcast_iter() {
                v.extend_from_slice(arr.values());
            }
            data.push(v);
        }
        Ok(Columns {
            names: names.iter().map(|n| n.as_ref().to_string()).collect(),
            data,
        })
    }

    /// The run of every row (`run_id`), for folds grouped by run.
    pub fn read_run_ids(&self) -> Result<Vec<u64>> {
        let c = self.read(&["run_id"])?;
        Ok(c.data[0].iter().map(|&v| v as u64).collect())
    }

    /// `[min, max]` of each named column (NaN and nulls ignored), one column
    /// of one shard in memory at a time. Non-numeric or absent names are
    /// skipped; a column with no value gives no range.
    pub fn ranges<S: AsRef<str>>(&self, names: &[S]) -> Result<NamedValues<[f64; 2]>> {
        let names: Vec<&str> = names
            .iter()
            .map(|n| n.as_ref())
            .filter(|n| self.check_columns(&[*n], "column").is_ok())
            .collect();
        let mut out = Vec::with_capacity(names.len());
        for n in names {
            let mut range: Option<[f64; 2]> = None;
            for shard in &self.shards {
                let df = self
                    .reader(shard)?
                    .with_columns(Some(vec![n.to_string()]))
                    .finish()
                    .map_err(|e| Error::file(shard, format!("reading the shard: {e}")))?;
                let c = df
                    .column(n)
                    .and_then(|c| c.cast(&DataType::Float64))
                    .map_err(|e| Error::column(shard, n, format!("cannot read as numbers: {e}")))?;
                let ca = c
                    .f64()
                    .map_err(|e| Error::column(shard, n, format!("cannot read as numbers: {e}")))?;
                for v in ca.iter().flatten().filter(|v| !v.is_nan()) {
                    range = Some(match range {
                        None => [v, v],
                        Some([lo, hi]) => [lo.min(v), hi.max(v)],
                    });
                }
            }
            if let Some(r) = range {
                out.push((n.to_string(), r));
            }
        }
        Ok(NamedValues(out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shard_names() {
        assert_eq!(
            parse_shard_name("part-00003-of-00008.parquet"),
            Some((3, 8))
        );
        assert_eq!(parse_shard_name(&shard_name(12, 875)), Some((12, 875)));
        for bad in [
            "part-00008-of-00008.parquet",
            "part-3-of-8.parquet",
            ".part-00000-of-00001.parquet.tmp-12",
            "runs.parquet",
            "part-0000a-of-00001.parquet",
        ] {
            assert_eq!(parse_shard_name(bad), None, "{bad}");
        }
    }

    #[test]
    fn a_folder_without_shards_is_an_empty_database() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("runs.parquet"), b"").unwrap();
        let e = Database::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("empty database"), "{e}");
        std::fs::write(dir.path().join("manifest.json"), r#"{"shard_count": 4}"#).unwrap();
        let e = Database::open(dir.path()).unwrap_err().to_string();
        assert!(e.contains("names 4 shard(s)"), "{e}");
    }

    /// The old layout (the parts directly in the folder, beside
    /// manifest.json and runs/) is refused with the way out, not read.
    #[test]
    fn a_folder_of_the_old_layout_is_refused_with_the_way_out() {
        let dir = tempfile::tempdir().unwrap();
        std::fs::write(dir.path().join("manifest.json"), r#"{"shard_count": 1}"#).unwrap();
        std::fs::write(dir.path().join("part-00000-of-00001.parquet"), b"").unwrap();
        let e = Database::open(dir.path()).unwrap_err().to_string();
        assert!(
            e.contains("older ptverify")
                && e.contains("part-00000-of-00001.parquet")
                && e.contains("--force"),
            "{e}"
        );
    }
}
