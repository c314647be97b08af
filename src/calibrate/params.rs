//! The params file of `ptverify calibrate`: which vehicle values to fit, within
//! which physical bounds, against which weighted objective.
//!
//! ```toml
//! seed = 1                  # orientation of the start simplex (default 1)
//! max_evaluations = 120     # budget of simulations per fit (default 120)
//! initial_step = 0.25       # start simplex size, fraction of each range (default 0.25)
//!
//! [[parameter]]
//! key = "engine.idle_fuel_rate_gps"   # a dotted vehicle key or `bsfc_scale`
//! min = 0.15
//! max = 0.35
//! # start = 0.25            # default: the vehicle file's value, else the midpoint
//!
//! [objective]               # weights; each term is squared and normalised
//! cycle_fuel = 1.0
//! fuel_rate_nccp = 1.0
//! ```

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

fn default_seed() -> u64 {
    1
}
fn default_budget() -> usize {
    120
}
fn default_step() -> f64 {
    0.25
}

/// The scale factors a calibration can fit: they must be writable into an
/// ordinary vehicle file (`bsfc_scale` becomes a scaled copy of the fuel map).
pub const CALIBRATABLE_SCALE_FACTORS: &[&str] = &["bsfc_scale"];

/// One parameter to fit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Parameter {
    /// A dotted key of the vehicle file (`engine.idle_fuel_rate_gps`) or a scale
    /// factor of [`CALIBRATABLE_SCALE_FACTORS`].
    pub key: String,
    pub min: f64,
    pub max: f64,
    pub start: Option<f64>,
}

/// The objective terms and their weights. Each term `e` is dimensionless, the
/// objective is `Σ_tests Σ_terms w · e²` over the number of tests:
///
/// | term | e |
/// |---|---|
/// | `cycle_fuel` | cycle fuel deviation, % / 2 % |
/// | `fuel_rate_nccp` | (1 − NCCP of the fuel rate) / 0.08 |
/// | `fuel_rate_rmse` | RMSE of the fuel rate / mean measured fuel rate |
/// | `coolant_rmse` | RMSE of the coolant temperature / 3 °C |
/// | `engine_speed_nccp` | (1 − NCCP of the engine speed) / 0.05 |
/// | `soc` | deviation of the SoC change / 0.01 |
/// | `combined_co2` | combined CO2 deviation (targets file), % / 2 % |
/// | `phase_co2` | RMS of the phase CO2 deviations (targets file), % / 4 % |
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Objective {
    #[serde(default)]
    pub cycle_fuel: f64,
    #[serde(default)]
    pub fuel_rate_nccp: f64,
    #[serde(default)]
    pub fuel_rate_rmse: f64,
    #[serde(default)]
    pub coolant_rmse: f64,
    #[serde(default)]
    pub engine_speed_nccp: f64,
    #[serde(default)]
    pub soc: f64,
    #[serde(default)]
    pub combined_co2: f64,
    #[serde(default)]
    pub phase_co2: f64,
}

/// An objective term: its name, the measured channel it needs (None: a
/// targets-file value), and its normalisation.
pub struct Term {
    pub name: &'static str,
    pub channel: Option<&'static str>,
}

impl Objective {
    pub const TERMS: &'static [Term] = &[
        Term {
            name: "cycle_fuel",
            channel: Some("fuel_rate_gps"),
        },
        Term {
            name: "fuel_rate_nccp",
            channel: Some("fuel_rate_gps"),
        },
        Term {
            name: "fuel_rate_rmse",
            channel: Some("fuel_rate_gps"),
        },
        Term {
            name: "coolant_rmse",
            channel: Some("coolant_temp_c"),
        },
        Term {
            name: "engine_speed_nccp",
            channel: Some("ice_speed_rpm"),
        },
        Term {
            name: "soc",
            channel: Some("soc"),
        },
        Term {
            name: "combined_co2",
            channel: None,
        },
        Term {
            name: "phase_co2",
            channel: None,
        },
    ];

    /// `(term, weight)` for every term, in [`Self::TERMS`] order.
    pub fn weights(&self) -> [(&'static str, f64); 8] {
        [
            ("cycle_fuel", self.cycle_fuel),
            ("fuel_rate_nccp", self.fuel_rate_nccp),
            ("fuel_rate_rmse", self.fuel_rate_rmse),
            ("coolant_rmse", self.coolant_rmse),
            ("engine_speed_nccp", self.engine_speed_nccp),
            ("soc", self.soc),
            ("combined_co2", self.combined_co2),
            ("phase_co2", self.phase_co2),
        ]
    }

    /// The terms with a weight > 0.
    pub fn active(&self) -> Vec<(&'static str, f64)> {
        self.weights()
            .into_iter()
            .filter(|(_, w)| *w > 0.0)
            .collect()
    }
}

/// The whole params file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParamsFile {
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default = "default_budget")]
    pub max_evaluations: usize,
    #[serde(default = "default_step")]
    pub initial_step: f64,
    #[serde(default)]
    pub parameter: Vec<Parameter>,
    pub objective: Objective,
}

impl ParamsFile {
    pub fn load(path: &Path) -> Result<ParamsFile> {
        let text = crate::io::input::read_text(path, "params file")?;
        Self::parse(&text, path)
    }

    /// Parses and checks a params file; errors name the file and the key.
    pub fn parse(text: &str, path: &Path) -> Result<ParamsFile> {
        let p: ParamsFile = toml::from_str(text).map_err(|e| {
            let mut m = e.to_string().trim_end().to_string();
            if m.contains("unknown field") && m.contains("cycle_fuel") {
                m.push_str(" (an unknown objective term)");
            }
            Error::file(path, m)
        })?;
        let at = |key: String, message: String| {
            Error::invalid(format!("{}: {key}", path.display()), message)
        };
        if p.parameter.is_empty() {
            return Err(at(
                "parameter".into(),
                "no [[parameter]] to fit: list at least one, with key, min and max".into(),
            ));
        }
        if p.parameter.len() > 12 {
            return Err(at(
                "parameter".into(),
                format!("{} parameters; at most 12 can be fitted", p.parameter.len()),
            ));
        }
        let mut seen = BTreeMap::new();
        for (i, q) in p.parameter.iter().enumerate() {
            let key = format!("parameter[{}] ({})", i + 1, q.key);
            if !q.key.contains('.') && !CALIBRATABLE_SCALE_FACTORS.contains(&q.key.as_str()) {
                return Err(at(key, format!("`{}` is neither a dotted key of the vehicle file (e.g. engine.idle_fuel_rate_gps) nor a scale factor a calibration can write ({})", q.key, CALIBRATABLE_SCALE_FACTORS.join(", "))));
            }
            if seen.insert(q.key.clone(), i).is_some() {
                return Err(at(key, "listed twice".into()));
            }
            if !(q.min.is_finite() && q.max.is_finite()) {
                return Err(at(key, "min and max must be finite numbers".into()));
            }
            if !(q.min < q.max) {
                return Err(at(
                    key,
                    format!("bound min = {} must be below max = {}", q.min, q.max),
                ));
            }

            if let Some(s) = q.start {
                if !(s >= q.min && s <= q.max) {
                    return Err(at(
                        key,
                        format!("start = {s} lies outside [{}, {}]", q.min, q.max),
                    ));
                }
            }
        }
        if p.objective.active().is_empty() {
            return Err(at(
                "objective".into(),
                "no term with a weight > 0; known terms: cycle_fuel, fuel_rate_nccp, fuel_rate_rmse, coolant_rmse, engine_speed_nccp, soc, combined_co2, phase_co2".into(),
            ));
        }
        for (name, w) in p.objective.weights() {
            if !(w >= 0.0 && w.is_finite()) {
                return Err(at(
                    format!("objective.{name}"),
                    format!("a weight must be a finite number >= 0, found {w}"),
                ));
            }
        }
        if p.max_evaluations < p.parameter.len() + 2 {
            return Err(at(
                "max_evaluations".into(),
                format!(
                    "{} is too few: the start simplex alone needs {}",
                    p.max_evaluations,
                    p.parameter.len() + 1
                ),
            ));
        }
        if !(p.initial_step > 0.0 && p.initial_step <= 1.0) {
            return Err(at(
                "initial_step".into(),
                format!("must lie in (0, 1], found {}", p.initial_step),
            ));
        }
        Ok(p)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const OK: &str = r#"
max_evaluations = 40
[[parameter]]
key = "engine.idle_torque_nm"
min = 5.0
max = 30.0
[objective]
cycle_fuel = 1.0
"#;

    fn err(text: &str) -> String {
        ParamsFile::parse(text, Path::new("p.toml"))
            .unwrap_err()
            .to_string()
    }

    #[test]
    fn parses_with_defaults() {
        let p = ParamsFile::parse(OK, Path::new("p.toml")).unwrap();
        assert_eq!(p.seed, 1);
        assert_eq!(p.parameter[0].key, "engine.idle_torque_nm");
        assert_eq!(p.objective.active(), vec![("cycle_fuel", 1.0)]);
    }

    #[test]
    fn malformed_files_name_file_and_key() {
        let e = err(&OK.replace("max_evaluations", "max_evals"));
        assert!(e.contains("p.toml") && e.contains("max_evals"), "{e}");
        let e = err(&OK.replace("min = 5.0", "min = 50.0"));
        assert!(e.contains("parameter[1]") && e.contains("min = 50"), "{e}");
        let e = err(&OK.replace("cycle_fuel = 1.0", "fuel_cycle = 1.0"));
        assert!(
            e.contains("fuel_cycle") && e.contains("objective term"),
            "{e}"
        );
        let e = err("[objective]\ncycle_fuel = 1.0\n");
        assert!(e.contains("no [[parameter]]"), "{e}");
        let e = err(&OK.replace("cycle_fuel = 1.0", "cycle_fuel = 0.0"));
        assert!(e.contains("no term with a weight"), "{e}");
        let e = err(&OK.replace("engine.idle_torque_nm", "mass_scale"));
        assert!(e.contains("mass_scale"), "{e}");
        let e = err(&OK.replace("max = 30.0", "max = 30.0\nstart = 40.0"));
        assert!(e.contains("outside"), "{e}");
    }
}
