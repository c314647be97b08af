//! The tests a calibration fits or validates on: each measured file read once
//! through the compare stage's library (import, cycle from the measured speed,
//! the signals to compare), then, for any vehicle, simulated and set against
//! the test by [`crate::compare::compare`] — the same metrics `ptverify
//! compare` reports.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::compare::{
    compare, cycle_of, signals_to_compare, split_repeats, CompareOptions, CompareSignal,
    MeasuredSide, Repeat, SimulatedSide,
};
use crate::cycle::Cycle;
use crate::error::{Error, Result};
use crate::measured::{load_measured, ChannelMap};
use crate::simulate::simulate_with;
use crate::strategy::StrategyConfig;
use crate::vehicle::{Factor, Vehicle};

use super::params::Objective;

/// What a test file cannot hold, from the `--targets` file: the test's own
/// conditions (vehicle keys that differ between tests of one vehicle, such as
/// the test mass and road load of WLTP-H and -L), and measured values that are
/// not time series (CO2 per phase of a type-approval test):
///
/// ```toml
/// [[test]]
/// file = "wltp_h.csv"                       # matched by file name
/// phase_end_s = [589, 1022, 1477, 1800]     # end of each phase, in the file's time
/// co2_g_per_km = [201.80, 164.75, 158.11, 188.62]
/// combined_co2_g_per_km = 176.97
/// [test.conditions]                         # dotted vehicle keys set for this test
/// "body.test_mass_kg" = 1815.0
/// ```
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TestTargets {
    pub file: String,
    #[serde(default)]
    pub phase_end_s: Vec<f64>,
    #[serde(default)]
    pub co2_g_per_km: Vec<f64>,
    pub combined_co2_g_per_km: Option<f64>,
    /// Dotted vehicle keys and their values for this test.
    #[serde(default)]
    pub conditions: std::collections::BTreeMap<String, f64>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct TargetsFile {
    test: Vec<TestTargets>,
}

/// Reads a targets file; errors name the file.
pub fn load_targets(path: &Path) -> Result<Vec<TestTargets>> {
    let text = crate::io::input::read_text(path, "targets file")?;
    let f: TargetsFile = toml::from_str(&text)
        .map_err(|e| Error::file(path, e.to_string().trim_end().to_string()))?;
    for t in &f.test {
        let at = |what: &str| format!("test `{}`: {what}", t.file);
        let mut last = 0.0;
        for (i, &end) in t.phase_end_s.iter().enumerate() {
            if !(end.is_finite() && end > last) {
                return Err(Error::file(
                    path,
                    at(&format!(
                        "phase_end_s[{i}] = {end}: each phase must end after the one before \
                         (expected strictly increasing times > 0 s)"
                    )),
                ));
            }
            last = end;
        }
        for (i, &co2) in t.co2_g_per_km.iter().enumerate() {
            if !(co2.is_finite() && co2 > 0.0) {
                return Err(Error::file(
                    path,
                    at(&format!(
                        "co2_g_per_km[{i}] = {co2}: expected a measured CO2 > 0 g/km"
                    )),
                ));
            }
        }
        if let Some(c) = t
            .combined_co2_g_per_km
            .filter(|c| !(c.is_finite() && *c > 0.0))
        {
            return Err(Error::file(
                path,
                at(&format!(
                    "combined_co2_g_per_km = {c}: expected a measured CO2 > 0 g/km"
                )),
            ));
        }
        // Against the range table (io::ranges): a CO2 of 1e300 g/km is no test.
        let ctx = format!("{}: test `{}`", path.display(), t.file);
        for &co2 in &t.co2_g_per_km {
            crate::io::ranges::check(&ctx, "phase_co2_g_per_km", co2)
                .map_err(|m| Error::file(path, at(&format!("co2_g_per_km: {m}"))))?;
        }
        if let Some(c) = t.combined_co2_g_per_km {
            crate::io::ranges::check(&ctx, "combined_co2_g_per_km", c)
                .map_err(|m| Error::file(path, at(&format!("combined_co2_g_per_km: {m}"))))?;
        }
        if t.phase_end_s.len() != t.co2_g_per_km.len() {
            return Err(Error::file(
                path,
                format!(
                    "test `{}`: {} phase ends but {} phase CO2 values",
                    t.file,
                    t.phase_end_s.len(),
                    t.co2_g_per_km.len()
                ),
            ));
        }
    }
    Ok(f.test)
}

/// One test, read and ready to be simulated again and again.
#[derive(Debug, Clone)]
pub struct TestCase {
    /// The file name (labels every output).
    pub label: String,
    pub path: PathBuf,
    repeats: Vec<Repeat>,
    cycle: Cycle,
    signals: Vec<CompareSignal>,
    measured_density_kg_per_l: Option<f64>,
    pub targets: Option<TestTargets>,
}

/// What a calibration looks at in one test, for one vehicle.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TestMetrics {
    pub test: String,
    pub fuel_sim_g: Option<f64>,
    pub fuel_meas_g: Option<f64>,
    /// Cycle fuel deviation, %.
    pub cycle_fuel_pct: Option<f64>,
    pub fuel_rate_nccp: Option<f64>,
    pub fuel_rate_rmse_gps: Option<f64>,
    pub fuel_rate_mean_meas_gps: Option<f64>,
    pub fuel_cut_off_sim_s: Option<f64>,
    pub fuel_cut_off_meas_s: Option<f64>,
    pub idle_fuel_sim_gps: Option<f64>,
    pub idle_fuel_meas_gps: Option<f64>,
    pub coolant_rmse_c: Option<f64>,
    pub engine_speed_nccp: Option<f64>,
    pub delta_soc_error: Option<f64>,
    /// Simulated CO2 per phase and its deviation from the targets, g/km and %.
    pub phase_co2_sim_g_per_km: Vec<f64>,
    pub phase_co2_pct: Vec<f64>,
    pub combined_co2_sim_g_per_km: Option<f64>,
    pub combined_co2_pct: Option<f64>,
}

impl TestMetrics {
    /// The normalised error of an objective term (see [`Objective`]), or why it
    /// is missing.
    pub fn term(&self, name: &str) -> Option<f64> {
        match name {
            "cycle_fuel" => self.cycle_fuel_pct.map(|e| e / 2.0),
            "fuel_rate_nccp" => self.fuel_rate_nccp.map(|n| (1.0 - n) / 0.08),
            "fuel_rate_rmse" => self
                .fuel_rate_rmse_gps
                .zip(self.fuel_rate_mean_meas_gps)
                .map(|(r, m)| r / m.max(1e-9)),
            "coolant_rmse" => self.coolant_rmse_c.map(|r| r / 3.0),
            "engine_speed_nccp" => self.engine_speed_nccp.map(|n| (1.0 - n) / 0.05),
            "soc" => self.delta_soc_error.map(|e| e / 0.01),
            "combined_co2" => self.combined_co2_pct.map(|e| e / 2.0),
            "phase_co2" if !self.phase_co2_pct.is_empty() => {
                let ms = self.phase_co2_pct.iter().map(|e| e * e).sum::<f64>()
                    / self.phase_co2_pct.len() as f64;
                Some(ms.sqrt() / 4.0)
            }
            _ => None,
        }
    }

    /// `Σ w · e²` over the objective's terms; a missing term is infinite (a
    /// simulation that cannot be compared is no fit).
    pub fn cost(&self, objective: &Objective) -> f64 {
        objective
            .active()
            .iter()
            .map(|(name, w)| match self.term(name) {
                Some(e) if e.is_finite() => w * e * e,
                _ => f64::INFINITY,
            })
            .sum()
    }
}

impl TestCase {
    /// Reads `path` through `map`; checks that it holds every channel the
    /// objective needs (`objective: None` for a validation test: no check
    /// beyond the speed) and, for the CO2 terms, that `targets` has the file.
    pub fn load(
        path: &Path,
        map: &ChannelMap,
        map_path: &Path,
        has_battery: bool,
        objective: Option<&Objective>,
        targets: &[TestTargets],
    ) -> Result<TestCase> {
        let label = path.file_name().map_or_else(
            || path.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        );
        let target = targets.iter().find(|t| t.file == label).cloned();
        if let Some(obj) = objective {
            for (term, _) in obj.active() {
                let t = super::params::Objective::TERMS
                    .iter()
                    .find(|t| t.name == term)
                    .expect("a known term");
                match t.channel {
                    Some(ch) if !map.channels.contains_key(ch) => {
                        return Err(Error::file(
                            path,
                            format!(
                                "the objective term `{term}` needs the channel `{ch}`, which the channel map {} does not have for this test",
                                map_path.display()
                            ),
                        ))
                    }
                    None => {
                        let ok = match (&target, term) {
                            (Some(t), "combined_co2") => t.combined_co2_g_per_km.is_some(),
                            (Some(t), "phase_co2") => !t.co2_g_per_km.is_empty(),
                            _ => false,
                        };
                        if !ok {
                            return Err(Error::file(
                                path,
                                format!("the objective term `{term}` needs this test's CO2 in a --targets file ([[test]] file = \"{label}\")"),
                            ));
                        }
                    }
                    _ => {}
                }
            }
        }
        let data = load_measured(path, map)?;
        let repeats = split_repeats(&data, 1)?;
        let (cycle, _) = cycle_of(&repeats[0])?;
        let signals = signals_to_compare(
            map.channels.keys().map(String::as_str),
            &[],
            has_battery,
            &format!("channel map {}", map_path.display()),
        )?;
        Ok(TestCase {
            label,
            path: path.to_path_buf(),
            repeats,
            cycle,
            signals,
            measured_density_kg_per_l: map
                .channels
                .get("fuel_rate_gps")
                .and_then(|c| c.fuel_density_kg_per_l),
            targets: target,
        })
    }

    /// Checks, before any search, that the test's conditions are keys of
    /// `base` and that its phases lie within its cycle.
    pub fn check(&self, base: &Vehicle, targets_path: &Path) -> Result<()> {
        let Some(t) = &self.targets else {
            return Ok(());
        };
        let factors: Vec<Factor> = t
            .conditions
            .iter()
            .map(|(k, v)| Factor::new(k, *v))
            .collect();
        if !factors.is_empty() {
            base.derive(&factors).map_err(|e| {
                Error::file(
                    targets_path,
                    format!("[test.conditions] of test `{}`: {e}", t.file),
                )
            })?;
        }
        let duration_s = self.cycle.duration_s();
        if let Some(&end) = t.phase_end_s.last().filter(|&&e| e > duration_s + 1e-9) {
            return Err(Error::file(
                targets_path,
                format!(
                    "test `{}`: the last phase ends at {end} s, after the test's {duration_s} s",
                    t.file
                ),
            ));
        }
        Ok(())
    }

    /// Simulates `vehicle` over the test's cycle and compares.
    pub fn evaluate(&self, vehicle: &Vehicle, strategy: &StrategyConfig) -> Result<TestMetrics> {
        let conditioned;
        let vehicle = match &self.targets {
            Some(t) if !t.conditions.is_empty() => {
                let factors: Vec<Factor> = t
                    .conditions
                    .iter()
                    .map(|(k, v)| Factor::new(k, *v))
                    .collect();
                conditioned = vehicle.derive(&factors).map_err(|e| {
                    Error::invalid(format!("test conditions of {}", self.label), e.to_string())
                })?;
                &conditioned
            }
            _ => vehicle,
        };
        let sim = simulate_with(vehicle, &self.cycle, strategy)?;
        let density = vehicle.engine.fuel_density_kg_per_l;
        let c = compare(
            &SimulatedSide {
                trace: &sim.trace,
                soc_start: sim.summary.soc_start,
                fuel_density_kg_per_l: density,
            },
            &MeasuredSide {
                fuel_density_kg_per_l: self.measured_density_kg_per_l.unwrap_or(density),
            },
            &self.repeats,
            &self.signals,
            &CompareOptions::default(),
        )
        .map_err(|e| Error::file(&self.path, e.to_string()))?;
        let metric = |signal: &str| {
            c.repeats[0]
                .metrics
                .iter()
                .find(|m| m.signal == signal)
                .cloned()
        };
        let row = |name: &str| c.quantity(name);
        let fuel = metric("fuel_rate_gps");
        let mean_meas = c
            .signals
            .iter()
            .position(|s| s.name == "fuel_rate_gps")
            .map(|i| {
                let meas = &c.repeats[0].aligned.columns[i].1;
                meas.iter().sum::<f64>() / meas.len().max(1) as f64
            });
        let mut m = TestMetrics {
            test: self.label.clone(),
            fuel_sim_g: row("fuel_g").and_then(|r| r.simulated),
            fuel_meas_g: row("fuel_g").and_then(|r| r.measured),
            cycle_fuel_pct: row("fuel_g").and_then(|r| r.deviation_pct),
            fuel_rate_nccp: fuel.as_ref().and_then(|f| f.nccp),
            fuel_rate_rmse_gps: fuel.as_ref().and_then(|f| f.rmse),
            fuel_rate_mean_meas_gps: mean_meas,
            fuel_cut_off_sim_s: row("fuel_cut_off_time_s").and_then(|r| r.simulated),
            fuel_cut_off_meas_s: row("fuel_cut_off_time_s").and_then(|r| r.measured),
            idle_fuel_sim_gps: row("idle_fuel_rate_gps").and_then(|r| r.simulated),
            idle_fuel_meas_gps: row("idle_fuel_rate_gps").and_then(|r| r.measured),
            coolant_rmse_c: metric("coolant_temp_c").and_then(|f| f.rmse),
            engine_speed_nccp: metric("ice_speed_rpm").and_then(|f| f.nccp),
            delta_soc_error: row("delta_soc")
                .and_then(|r| r.simulated.zip(r.measured))
                .map(|(s, m)| s - m),
            ..TestMetrics::default()
        };
        if let Some(t) = &self.targets {
            // CO2 per phase from the simulated trace, over the test's own phases.
            let k = vehicle.engine.co2_g_per_g_fuel;
            let trace = &sim.trace;
            let mut start = 0usize;
            let (mut fuel_all, mut km_all) = (0.0, 0.0);
            for (i, &end_s) in t.phase_end_s.iter().enumerate() {
                let end = trace.t_s.partition_point(|&ts| ts <= end_s + 1e-9);
                let fuel_g: f64 = trace.fuel_rate_gps[start..end].iter().sum();
                let km: f64 = trace.speed_kmh[start..end].iter().sum::<f64>() / 3600.0;
                fuel_all += fuel_g;
                km_all += km;
                let co2 = fuel_g * k / km.max(1e-9);
                m.phase_co2_sim_g_per_km.push(co2);
                m.phase_co2_pct
                    .push(100.0 * (co2 - t.co2_g_per_km[i]) / t.co2_g_per_km[i]);
                start = end;
            }
            if t.phase_end_s.is_empty() {
                fuel_all = trace.fuel_rate_gps.iter().sum();
                km_all = trace.speed_kmh.iter().sum::<f64>() / 3600.0;
            }
            let combined = fuel_all * k / km_all.max(1e-9);
            m.combined_co2_sim_g_per_km = Some(combined);
            m.combined_co2_pct = t
                .combined_co2_g_per_km
                .map(|target| 100.0 * (combined - target) / target);
        }
        Ok(m)
    }
}
