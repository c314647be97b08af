//! What `ptverify calibrate` writes: `vehicle.toml` (an ordinary vehicle file
//! with the calibrated values, its maps referred to from the output folder)
//! and `history.parquet` (every evaluation of every fit); `calibration.json`
//! is [`super::file::CalibrationFile`].

use std::path::{Component, Path, PathBuf};

use crate::error::{Error, Result};
use crate::io::atomic::write_bytes;
use crate::io::columns::Columns;
use crate::io::csv_table::NumericTable;
use crate::vehicle::Vehicle;

use super::fit::Fit;
use super::params::ParamsFile;

/// `target` relative to the folder `dir` (both made absolute first).
pub fn relative_path(target: &Path, dir: &Path) -> Result<PathBuf> {
    let abs = |p: &Path| -> Result<PathBuf> {
        std::fs::canonicalize(p).map_err(|e| Error::io(format!("resolving {}", p.display()), e))
    };
    let (t, d) = (abs(target)?, abs(dir)?);
    let tc: Vec<Component> = t.components().collect();
    let dc: Vec<Component> = d.components().collect();
    let common = tc.iter().zip(&dc).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..dc.len() {
        out.push("..");
    }
    for c in &tc[common..] {
        out.push(c.as_os_str());
    }
    Ok(out)
}

/// The map-file keys of a vehicle file.
const MAP_KEYS: &[&str] = &[
    "engine.fuel_map_csv",
    "engine.full_load_csv",
    "machine.efficiency_map_csv",
    "machine.torque_limits_csv",
    "battery.cell_ocv_csv",
];

/// The calibrated vehicle file's text, for the folder `out` (which must exist):
/// the source file with the calibrated keys set, `bsfc_scale` applied to a copy
/// of the fuel map written into `out`, and the map paths made relative to `out`.
pub fn calibrated_vehicle_toml(
    base: &Vehicle,
    params: &ParamsFile,
    values: &[f64],
    out: &Path,
    header: &str,
) -> Result<String> {
    let src = &base.source;
    let text = std::fs::read_to_string(src)
        .map_err(|e| Error::io(format!("reading vehicle file {}", src.display()), e))?;
    let mut doc: toml::Value =
        toml::from_str(&text).map_err(|e| Error::file(src, format!("not valid TOML: {e}")))?;
    let src_dir = src.parent().unwrap_or(Path::new("."));
    for key in MAP_KEYS {
        let (table, name) = key.split_once('.').expect("dotted");
        if let Some(toml::Value::String(p)) = doc.get_mut(table).and_then(|t| t.get_mut(name)) {
            let rel = relative_path(&src_dir.join(&*p), out)?;
            *p = rel.display().to_string();
        }
    }
    for (p, &v) in params.parameter.iter().zip(values) {
        if p.key == "bsfc_scale" {
            let map_rel = fuel_map_of(&doc, src)?;
            let map_path = out.join(&map_rel);
            let map_text = std::fs::read_to_string(&map_path)
                .map_err(|e| Error::io(format!("reading {}", map_path.display()), e))?;
            let table = NumericTable::parse(
                &map_text,
                &map_path,
                &["speed_rpm", "torque_nm", "fuel_rate_gps"],
                &[],
            )?;
            let mut csv = String::from("speed_rpm,torque_nm,fuel_rate_gps\n");
            for ((n, t), f) in table
                .column("speed_rpm")
                .iter()
                .zip(table.column("torque_nm"))
                .zip(table.column("fuel_rate_gps"))
            {
                csv.push_str(&format!("{n},{t},{}\n", f * v));
            }
            write_bytes(&out.join("engine_fuel_map.csv"), csv.as_bytes())?;
            doc["engine"]["fuel_map_csv"] = toml::Value::String("engine_fuel_map.csv".into());
        } else {
            crate::vehicle::set_dotted_key(&mut doc, &p.key, v)
                .map_err(|m| Error::invalid(format!("parameter `{}`", p.key), m))?;
        }
    }
    let body = toml::to_string_pretty(&doc)
        .map_err(|e| Error::invalid("writing the calibrated vehicle file", e.to_string()))?;
    Ok(format!("{header}\n{body}"))
}

/// The engine's `fuel_map_csv`, which a calibrated `bsfc_scale` is written
/// into (a generic engine has none: its fuel comes from the spec sheet).
fn fuel_map_of(doc: &toml::Value, src: &Path) -> Result<String> {
    doc.get("engine")
        .and_then(|e| e.get("fuel_map_csv"))
        .and_then(|v| v.as_str())
        .map(str::to_string)
        .ok_or_else(|| {
            Error::file(
                src,
                "parameter `bsfc_scale` needs engine.fuel_map_csv (a map engine) to write the \
                 calibrated vehicle; for model = \"generic\" calibrate engine.peak_efficiency \
                 or the spec-sheet keys instead",
            )
        })
}

/// Checks before any fit that the calibrated vehicle can be written: a
/// `bsfc_scale` parameter needs a map engine.
pub fn check_writable(base: &Vehicle, params: &ParamsFile) -> Result<()> {
    if !params.parameter.iter().any(|p| p.key == "bsfc_scale") {
        return Ok(());
    }
    let src = &base.source;
    let text = std::fs::read_to_string(src)
        .map_err(|e| Error::io(format!("reading vehicle file {}", src.display()), e))?;
    let doc: toml::Value =
        toml::from_str(&text).map_err(|e| Error::file(src, format!("not valid TOML: {e}")))?;
    fuel_map_of(&doc, src).map(|_| ())
}

/// The header comment of the calibrated vehicle file.
pub fn header(base: &Vehicle, params: &ParamsFile, fit: &Fit, values: &[f64]) -> String {
    let mut h = format!(
        "# Calibrated by `ptverify calibrate` (ptverify {}) from {}\n# on the tests: {}\n# objective (weights): {}\n# objective {:.6} at the start, {:.6} at the optimum, {} evaluations ({}).\n# Calibrated values (bounds; start):\n",
        env!("CARGO_PKG_VERSION"),
        base.source.display(),
        fit.tests.join(", "),
        params
            .objective
            .active()
            .iter()
            .map(|(n, w)| format!("{n} = {w}"))
            .collect::<Vec<_>>()
            .join(", "),
        fit.objective_start,
        fit.objective_optimum,
        fit.history.len(),
        fit.stopped
    );
    for ((p, v), s) in params.parameter.iter().zip(values).zip(&fit.start) {
        h.push_str(&format!(
            "#   {} = {v:.6}   ([{}, {}]; {s})\n",
            p.key, p.min, p.max
        ));
    }
    h
}

/// `history.parquet`: one row per evaluation of every fit (`fit` = `all`, or
/// `without <test>` for a cross-validation fit).
pub fn write_history(path: &Path, params: &ParamsFile, fits: &[(String, &Fit)]) -> Result<()> {
    let mut fit_col = Vec::new();
    let mut index = Vec::new();
    let mut objective = Vec::new();
    let mut values: Vec<Vec<f64>> = vec![Vec::new(); params.parameter.len()];
    for (name, f) in fits {
        for e in &f.history {
            fit_col.push(name.clone());
            index.push(e.index as i64);
            objective.push(e.objective);
            for (k, v) in e.values.iter().enumerate() {
                values[k].push(*v);
            }
        }
    }
    let mut table = Columns::new();
    table
        .str("fit", "-", fit_col)
        .i64("evaluation", "-", index)
        .f64("objective", "-", objective);
    for (p, v) in params.parameter.iter().zip(values) {
        table.f64(&p.key, "as the key", v);
    }
    table.write(path, Vec::new())
}
