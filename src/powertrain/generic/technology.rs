//! Which generic-engine technology a fleet row describes.
//!
//! A fleet row (the EPA test car list, say) gives an engine's displacement,
//! rated power, cylinder count and fuel, but not whether it is turbocharged or
//! runs an Atkinson cycle. [`technology_for_row`] decides, in this order:
//!
//! 1. **The override table** (`data/fleet/engine_technology_overrides.csv`,
//!    [`TechnologyOverrides`]): the first line whose make, model prefix and
//!    (where given) displacement and rated power match the row gives the
//!    technology, with its published source. This is the only way to
//!    `si_atkinson` (a row cannot show the cycle) and the way to correct the
//!    rule below where it is known to err (naturally aspirated high-revving
//!    engines, mildly rated turbos).
//! 2. **Diesel fuel** gives `diesel`.
//! 3. **The rated-power BMEP rule**: the brake mean effective pressure at the
//!    rated point, `BMEP = 1200 · P / (V_d · n)` bar (P in kW, V_d in L, n in
//!    rpm, four-stroke), above [`TURBO_RATED_BMEP_MIN_BAR`] is a pressure
//!    charger's (`si_turbo`), otherwise `si_na`. The best naturally aspirated
//!    road engines stay below it at their rated point (Porsche 911 GT3 4.0 L,
//!    375 kW at 8 400 rpm: 13.4 bar; Ferrari 812 6.5 L, 588 kW at 8 500 rpm:
//!    12.8 bar; Toyota A25A-FKS 2.5 L, 151 kW at 6 600 rpm: 11.0 bar); turbo
//!    and supercharged engines are above it (Honda L15B7 1.5 L, 140 kW at
//!    6 000 rpm: 18.7 bar; Ford 3.5 L EcoBoost, 298 kW at 5 000 rpm: 20.4 bar;
//!    Rolls-Royce 6.75 L twin-turbo V12, 420 kW at 5 000 rpm: 14.9 bar).
//!    Without a rated speed the rule takes [`DEFAULT_RATED_SPEED_RPM`]
//!    (6 000 rpm): it then reads as a plain kW/L rule,
//!    turbo above 14 × 6 000 / 1 200 = 70 kW/L, whose two known misreadings
//!    (naturally aspirated high-revving engines above 70 kW/L, mildly rated
//!    turbos below it) the table corrects where a source says so.
//!
//! The constants are engineering values, not fits: 14 bar lies between the
//! highest naturally aspirated and the lowest pressure-charged rated-point
//! BMEP of the engines quoted above (from their published ratings); 6 000 rpm
//! is a common rated speed of both kinds. The row's cylinder count is not
//! used by the rule: a rated speed estimated from it (the speed of a square
//! engine of the row's cylinders at a mean piston speed of 20 m/s,
//! [`estimated_rated_speed_rpm`], kept for a row that needs a rated-speed
//! guess) was tried and dropped, because it raises the kW/L threshold for
//! small cylinders to 80-90 kW/L and so reads the low-rated small turbos (GM
//! 1.2-1.5 L, Kia 1.6 T, Mitsubishi 1.5 T, Volvo T4) as naturally aspirated:
//! on the MY2022 HWFET rows whose technology it changed it left the median
//! |error| of the 32 rows it made `si_na` at 4.8 % against 4.7 % with the
//! kW/L rule (`cargo run --release --example technology_rows_hwfet` before
//! this change; docs/spec-sheet.md).
//!
//! Pure functions: the fleet stage reads the table file and passes its text to
//! [`TechnologyOverrides::parse`].

use std::path::{Path, PathBuf};

use super::engine::Technology;
use crate::error::{Error, Result};
use crate::io::csv_table::rule_table;

/// Rated-point BMEP above which a spark-ignition engine is taken to be
/// pressure charged, bar.
pub const TURBO_RATED_BMEP_MIN_BAR: f64 = 14.0;

/// Rated speed the rule takes for a row without one, rpm (the rule is then
/// kW/L above 70).
pub const DEFAULT_RATED_SPEED_RPM: f64 = 6000.0;

/// Mean piston speed at the rated point of a naturally aspirated engine
/// ([`estimated_rated_speed_rpm`]), m/s: the middle of common naturally
/// aspirated engines' (A25A-FKS 103.4 mm at 6 600 rpm: 22.7 m/s; Mazda 2.0
/// Skyactiv-G 91.2 mm at 6 000 rpm: 18.2 m/s; Toyota 2GR 83 mm at 6 600 rpm:
/// 18.3 m/s; Ford 5.0 Coyote 92.7 mm at 7 000 rpm: 21.6 m/s).
pub const NA_RATED_PISTON_SPEED_MPS: f64 = 20.0;

/// The columns of the override table, in order.
pub const OVERRIDE_COLUMNS: [&str; 6] = [
    "make",
    "model",
    "displacement_l",
    "rated_power_hp",
    "technology",
    "source",
];

/// Tolerance on the table's displacement, L (EPA writes 2.5 or 2.487).
const DISPLACEMENT_TOLERANCE_L: f64 = 0.06;
/// Tolerance on the table's rated power, hp.
const POWER_TOLERANCE_HP: f64 = 0.5;

/// What a fleet row says about its engine.
#[derive(Debug, Clone, PartialEq)]
pub struct EngineRow<'a> {
    pub make: &'a str,
    pub model: &'a str,
    pub displacement_l: f64,
    pub rated_power_kw: f64,
    /// Not used by the rule (module documentation); `None`: the row gives none.
    pub cylinders: Option<u32>,
    /// `None`: the row gives no rated speed ([`DEFAULT_RATED_SPEED_RPM`]).
    pub rated_speed_rpm: Option<f64>,
    /// Compression-ignition fuel (diesel).
    pub diesel: bool,
}

/// Why a row got its technology.
#[derive(Debug, Clone, PartialEq)]
pub enum Basis {
    /// A line of the override table (1-based line number in the file).
    Override { line: usize, source: String },
    /// Diesel fuel.
    DieselFuel,
    /// The rated-power BMEP rule, with the rated speed it used and whether
    /// that speed was estimated.
    RatedBmep {
        bmep_bar: f64,
        rated_speed_rpm: f64,
        speed_estimated: bool,
    },
}

impl Basis {
    /// A short name for tables: `override`, `diesel_fuel`, `rated_bmep`.
    pub fn name(&self) -> &'static str {
        match self {
            Basis::Override { .. } => "override",
            Basis::DieselFuel => "diesel_fuel",
            Basis::RatedBmep { .. } => "rated_bmep",
        }
    }
}

/// The technology of a row and why.
#[derive(Debug, Clone, PartialEq)]
pub struct TechnologyChoice {
    pub technology: Technology,
    pub basis: Basis,
}

/// One line of the override table.
#[derive(Debug, Clone, PartialEq)]
pub struct OverrideRule {
    /// Compared without case.
    pub make: String,
    /// A prefix of the row's model, compared without case; `*` matches any.
    pub model: String,
    pub displacement_l: Option<f64>,
    pub rated_power_hp: Option<f64>,
    pub technology: Technology,
    pub source: String,
    /// 1-based line in the file (the header is line 1).
    pub line: usize,
}

impl OverrideRule {
    fn matches(&self, row: &EngineRow) -> bool {
        if !self.make.eq_ignore_ascii_case(row.make.trim()) {
            return false;
        }
        let model = row.model.trim().to_ascii_lowercase();
        if self.model != "*" && !model.starts_with(&self.model.to_ascii_lowercase()) {
            return false;
        }
        if let Some(d) = self.displacement_l {
            if (d - row.displacement_l).abs() > DISPLACEMENT_TOLERANCE_L {
                return false;
            }
        }
        if let Some(hp) = self.rated_power_hp {
            let row_hp = row.rated_power_kw / crate::units::KW_PER_HP;
            if (hp - row_hp).abs() > POWER_TOLERANCE_HP {
                return false;
            }
        }
        true
    }
}

/// The per-make/model override table (`engine_technology_overrides.csv`).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct TechnologyOverrides {
    pub path: PathBuf,
    pub rules: Vec<OverrideRule>,
}

impl TechnologyOverrides {
    /// Parses the table's text. Columns (a header line, in this order):
    /// `make, model, displacement_l, rated_power_hp, technology, source`;
    /// `displacement_l` and `rated_power_hp` may be empty (any), `model` may be
    /// `*` (any model of the make), `source` must not be empty. Lines starting
    /// with `#` are comments. Errors name the file and line.
    pub fn parse(text: &str, path: &Path) -> Result<TechnologyOverrides> {
        let mut rules = Vec::new();
        for (line, cells) in rule_table(text, path, &OVERRIDE_COLUMNS, "rules")? {
            let cell = |i: usize| cells[i].as_str();
            let number = |i: usize| -> Result<Option<f64>> {
                let c = cell(i);
                if c.is_empty() {
                    return Ok(None);
                }
                match c.parse::<f64>() {
                    Ok(v) if v > 0.0 && v.is_finite() => Ok(Some(v)),
                    _ => Err(Error::line(
                        path,
                        line,
                        format!(
                            "column `{}`: expected a number > 0 or nothing, found `{c}`",
                            OVERRIDE_COLUMNS[i]
                        ),
                    )),
                }
            };
            if cell(0).is_empty() || cell(1).is_empty() {
                return Err(Error::line(
                    path,
                    line,
                    "columns `make` and `model` must not be empty (`*` for any model)",
                ));
            }
            let technology = parse_technology(cell(4)).ok_or_else(|| {
                Error::line(
                    path,
                    line,
                    format!(
                        "column `technology`: unknown `{}`; expected one of {}",
                        cell(4),
                        Technology::ALL
                            .iter()
                            .map(|t| format!("`{}`", t.name()))
                            .collect::<Vec<_>>()
                            .join(", ")
                    ),
                )
            })?;
            if cell(5).is_empty() {
                return Err(Error::line(
                    path,
                    line,
                    "column `source`: every line says where its technology is published",
                ));
            }
            rules.push(OverrideRule {
                make: cell(0).to_string(),
                model: cell(1).to_string(),
                displacement_l: number(2)?,
                rated_power_hp: number(3)?,
                technology,
                source: cell(5).to_string(),
                line,
            });
        }
        Ok(TechnologyOverrides {
            path: path.to_path_buf(),
            rules,
        })
    }

    /// The first line that matches the row.
    pub fn find(&self, row: &EngineRow) -> Option<&OverrideRule> {
        self.rules.iter().find(|r| r.matches(row))
    }
}

fn parse_technology(text: &str) -> Option<Technology> {
    Technology::ALL.into_iter().find(|t| t.name() == text)
}

/// Rated speed of a naturally aspirated engine of this size, rpm: the speed at
/// which a square engine (bore = stroke) of `cylinders` cylinders reaches a
/// mean piston speed of [`NA_RATED_PISTON_SPEED_MPS`].
pub fn estimated_rated_speed_rpm(displacement_l: f64, cylinders: u32) -> f64 {
    let cylinders = cylinders.max(1) as f64;
    let stroke_m = (4.0 * displacement_l * 1e-3 / cylinders / std::f64::consts::PI).cbrt();
    NA_RATED_PISTON_SPEED_MPS * 60.0 / (2.0 * stroke_m)
}

/// Brake mean effective pressure of a four-stroke engine at `power_kw` and
/// `speed_rpm`, bar.
pub fn rated_bmep_bar(power_kw: f64, displacement_l: f64, speed_rpm: f64) -> f64 {
    1200.0 * power_kw / (displacement_l * speed_rpm)
}

/// The technology of a fleet row (module documentation: the table, diesel
/// fuel, then the rated-power BMEP rule). Rows with a non-positive
/// displacement, power or speed fall to `si_na` through the rule only if the
/// numbers are usable; the caller checks the row's numbers first (the vehicle
/// loader refuses them with the key).
pub fn technology_for_row(row: &EngineRow, overrides: &TechnologyOverrides) -> TechnologyChoice {
    if let Some(rule) = overrides.find(row) {
        return TechnologyChoice {
            technology: rule.technology,
            basis: Basis::Override {
                line: rule.line,
                source: rule.source.clone(),
            },
        };
    }
    if row.diesel {
        return TechnologyChoice {
            technology: Technology::Diesel,
            basis: Basis::DieselFuel,
        };
    }
    let (rated_speed_rpm, speed_estimated) = match row.rated_speed_rpm {
        Some(n) if n > 0.0 && n.is_finite() => (n, false),
        _ => (DEFAULT_RATED_SPEED_RPM, true),
    };
    let bmep_bar = rated_bmep_bar(row.rated_power_kw, row.displacement_l, rated_speed_rpm);
    let technology = if bmep_bar > TURBO_RATED_BMEP_MIN_BAR {
        Technology::SiTurbo
    } else {
        Technology::SiNa
    };
    TechnologyChoice {
        technology,
        basis: Basis::RatedBmep {
            bmep_bar,
            rated_speed_rpm,
            speed_estimated,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::units::KW_PER_HP;

    fn row<'a>(make: &'a str, model: &'a str, l: f64, hp: f64, z: u32) -> EngineRow<'a> {
        EngineRow {
            make,
            model,
            displacement_l: l,
            rated_power_kw: hp * KW_PER_HP,
            cylinders: Some(z),
            rated_speed_rpm: None,
            diesel: false,
        }
    }

    #[test]
    fn the_bmep_rule_matches_hand_values() {
        // A25A-FKS: 151 kW at 6600 rpm in 2.487 L: 1200·151/(2.487·6600) = 11.04 bar.
        assert!((rated_bmep_bar(151.0, 2.487, 6600.0) - 11.039).abs() < 1e-3);
        // Square 0.5 L cylinder: S = (4·0.5e-3/π)^(1/3) = 0.08603 m; n = 20·60/(2S).
        let s = (4.0 * 0.5e-3 / std::f64::consts::PI).cbrt();
        let n = estimated_rated_speed_rpm(2.0, 4);
        assert!((n - 600.0 / s).abs() < 1e-9, "{n}");
        assert!((n - 6974.7).abs() < 0.1, "{n}");
        let none = TechnologyOverrides::default();
        // Camry 2.5, 203 hp (60.9 kW/L): 12.2 bar at 6000 rpm: naturally aspirated.
        let camry = technology_for_row(&row("TOYOTA", "CAMRY LE/SE", 2.487, 203.0, 4), &none);
        assert_eq!(camry.technology, Technology::SiNa);
        // Honda 1.5 T, 192 hp (95.4 kW/L): 19.1 bar at 6000 rpm: turbo.
        let accord = technology_for_row(&row("HONDA", "ACCORD", 1.5, 192.0, 4), &none);
        assert_eq!(accord.technology, Technology::SiTurbo);
        match accord.basis {
            Basis::RatedBmep {
                bmep_bar,
                speed_estimated,
                ..
            } => {
                assert!(speed_estimated);
                assert!((bmep_bar - 1200.0 * 192.0 * KW_PER_HP / (1.5 * 6000.0)).abs() < 1e-12);
                assert!((bmep_bar - 19.09).abs() < 0.01, "{bmep_bar}");
            }
            other => panic!("{other:?}"),
        }
        // The rule is kW/L > 70 without a speed: 70.0 is NA, 70.1 turbo.
        let at = |kw_per_l: f64| {
            let r = EngineRow {
                rated_power_kw: 2.0 * kw_per_l,
                ..row("X", "Y", 2.0, 0.0, 4)
            };
            technology_for_row(&r, &none).technology
        };
        assert_eq!(at(70.0), Technology::SiNa);
        assert_eq!(at(70.1), Technology::SiTurbo);
        // A given rated speed is used as given: the GT3's 8400 rpm keeps it NA.
        let mut gt3 = row("Porsche", "911 GT3", 4.0, 502.0, 6);
        assert_eq!(
            technology_for_row(&gt3, &none).technology,
            Technology::SiTurbo
        );
        gt3.rated_speed_rpm = Some(8400.0);
        assert_eq!(technology_for_row(&gt3, &none).technology, Technology::SiNa);
        // Diesel fuel wins over the rule.
        let mut d = row("RAM", "1500", 3.0, 260.0, 6);
        d.diesel = true;
        assert_eq!(technology_for_row(&d, &none).technology, Technology::Diesel);
    }

    const TABLE: &str = "make,model,displacement_l,rated_power_hp,technology,source
# comment lines are skipped
Porsche,911 GT3,4.0,,si_na,naturally aspirated 4.0 L
TOYOTA,CAMRY,2.487,,si_atkinson,Dynamic Force
MAZDA,*,2.5,227,si_turbo,Skyactiv-G 2.5T
MAZDA,*,,,si_na,Skyactiv-G
";

    #[test]
    fn the_first_matching_line_of_the_table_wins() {
        let t = TechnologyOverrides::parse(TABLE, Path::new("o.csv")).unwrap();
        assert_eq!(t.rules.len(), 4);
        let none = TechnologyOverrides::default();
        let gt3 = row("porsche", "911 GT3 Touring", 4.0, 502.0, 6);
        let c = technology_for_row(&gt3, &t);
        assert_eq!(c.technology, Technology::SiNa);
        assert_eq!(
            c.basis,
            Basis::Override {
                line: 3,
                source: "naturally aspirated 4.0 L".into()
            }
        );
        // Make and model prefix without case; the displacement within 0.06 L.
        let camry = row("Toyota", "camry xle/xse", 2.5, 206.0, 4);
        assert_eq!(
            technology_for_row(&camry, &t).technology,
            Technology::SiAtkinson
        );
        // The V6 Camry (3.456 L) is not the 2.5's line: the rule decides.
        let v6 = row("TOYOTA", "CAMRY XSE", 3.456, 301.0, 6);
        assert_eq!(technology_for_row(&v6, &t), technology_for_row(&v6, &none));
        // A rated power picks the turbo of two 2.5 L Mazdas; `*` any model.
        let turbo = row("MAZDA", "CX-5", 2.5, 227.0, 4);
        let na = row("MAZDA", "CX-5", 2.5, 187.0, 4);
        assert_eq!(
            technology_for_row(&turbo, &t).technology,
            Technology::SiTurbo
        );
        assert_eq!(technology_for_row(&na, &t).technology, Technology::SiNa);
        match technology_for_row(&na, &t).basis {
            Basis::Override { line, .. } => assert_eq!(line, 6),
            other => panic!("{other:?}"),
        }
    }

    #[test]
    fn a_malformed_table_is_refused_naming_file_and_line() {
        let p = Path::new("data/fleet/o.csv");
        let e = TechnologyOverrides::parse("make,model\nA,B\n", p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("data/fleet/o.csv:1") && e.contains("header"),
            "{e}"
        );
        let e = TechnologyOverrides::parse("# only a comment\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("empty"), "{e}");
        let bad = "make,model,displacement_l,rated_power_hp,technology,source\n# c\nA,B,,si_na,x\n";
        let e = TechnologyOverrides::parse(bad, p).unwrap_err().to_string();
        assert!(e.contains(":3") && e.contains("expected 6 cells"), "{e}");
        let bad = "make,model,displacement_l,rated_power_hp,technology,source\nA,B,,,si_rotary,x\n";
        let e = TechnologyOverrides::parse(bad, p).unwrap_err().to_string();
        assert!(e.contains(":2") && e.contains("si_rotary"), "{e}");
        let bad = "make,model,displacement_l,rated_power_hp,technology,source\nA,B,two,,si_na,x\n";
        let e = TechnologyOverrides::parse(bad, p).unwrap_err().to_string();
        assert!(e.contains("displacement_l") && e.contains("`two`"), "{e}");
        let bad = "make,model,displacement_l,rated_power_hp,technology,source\nA,B,,,si_na,\n";
        let e = TechnologyOverrides::parse(bad, p).unwrap_err().to_string();
        assert!(e.contains("source"), "{e}");
    }
}
