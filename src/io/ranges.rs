//! The one range table of every physical input: its unit, the plausible
//! range (a value outside it is taken, with a warning), the hard range (a
//! value outside it is an error: no car has it, and the arithmetic would
//! overflow or divide by nothing), and whether it must be a whole number.
//!
//! The vehicle loader checks every numeric key of a vehicle file against it
//! (after factors, so a calibration bound, a fleet row or a sweep level that
//! sets a key is checked alike), the map CSVs by column, the cycle reader by
//! column and step, the fleet stage through the vehicle files it writes, the
//! calibration's params (bounds) and targets by their keys. A key not in the
//! table has only the checks its reader makes (positive, a fraction, ...).
//!
//! The hard limits are set so that no shipped vehicle, cycle, map or EPA
//! fleet row is refused (`tests/it/robust.rs` loads every one); the plausible
//! ones so that none of them warns.
//!
//! Warnings go to a process-wide list ([`warn`]) that the command line prints
//! once each at the end of a command ([`take_warnings`]), so a sweep of a
//! thousand runs over a heavy car warns once.

use std::sync::Mutex;

/// One physical input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Range {
    /// A dotted key of a vehicle file, a CSV column, or a named input.
    pub key: &'static str,
    pub unit: &'static str,
    /// Outside it: a warning.
    pub plausible: (f64, f64),
    /// Outside it: an error.
    pub hard: (f64, f64),
    /// The value must be a whole number (a count).
    pub integer: bool,
}

const fn r(
    key: &'static str,
    unit: &'static str,
    plausible: (f64, f64),
    hard: (f64, f64),
) -> Range {
    Range {
        key,
        unit,
        plausible,
        hard,
        integer: false,
    }
}

const fn count(key: &'static str, plausible: (f64, f64), hard: (f64, f64)) -> Range {
    Range {
        key,
        unit: "-",
        plausible,
        hard,
        integer: true,
    }
}

/// Every range, by key. Vehicle keys first (`body.`, `road_load.`, ...),
/// then the map and cycle columns, then the other named inputs.
pub const RANGES: &[Range] = &[
    // The body: a light quadricycle to a heavy-duty truck.
    r("body.test_mass_kg", "kg", (400.0, 6000.0), (50.0, 60_000.0)),
    r("body.rotating_mass_factor", "-", (1.0, 1.25), (0.5, 3.0)),
    r("body.wheel_radius_m", "m", (0.15, 0.6), (0.05, 2.0)),
    // Road load (EPA target coefficients of the 2022 fleet: A 16-93 lbf,
    // B -0.74-1.35 lbf/mph, C 0.011-0.22 lbf/mph²).
    r("road_load.f0_n", "N", (0.0, 2000.0), (-10_000.0, 100_000.0)),
    r(
        "road_load.f1_n_per_mps",
        "N/(m/s)",
        (-50.0, 100.0),
        (-1000.0, 1000.0),
    ),
    r(
        "road_load.f1_n_per_kmh",
        "N/(km/h)",
        (-15.0, 30.0),
        (-300.0, 300.0),
    ),
    r(
        "road_load.f2_n_per_mps2",
        "N/(m/s)²",
        (0.0, 10.0),
        (-10.0, 100.0),
    ),
    r(
        "road_load.f2_n_per_kmh2",
        "N/(km/h)²",
        (0.0, 0.8),
        (-1.0, 10.0),
    ),
    r(
        "auxiliaries.electrical_power_kw",
        "kW",
        (0.0, 5.0),
        (0.0, 100.0),
    ),
    r(
        "auxiliaries.mechanical_power_kw",
        "kW",
        (0.0, 5.0),
        (0.0, 100.0),
    ),
    // The engine.
    r(
        "engine.idle_speed_rpm",
        "rpm",
        (400.0, 1500.0),
        (100.0, 5000.0),
    ),
    r("engine.idle_torque_nm", "N·m", (0.0, 100.0), (0.0, 2000.0)),
    r("engine.loss_factor", "-", (0.0, 0.2), (0.0, 1.0)),
    r(
        "engine.speed_min_rpm",
        "rpm",
        (300.0, 2000.0),
        (50.0, 10_000.0),
    ),
    r(
        "engine.speed_max_rpm",
        "rpm",
        (2000.0, 12_000.0),
        (500.0, 25_000.0),
    ),
    r(
        "engine.fuel_density_kg_per_l",
        "kg/L",
        (0.6, 0.9),
        (0.05, 2.0),
    ),
    r("engine.co2_g_per_g_fuel", "g/g", (2.5, 3.5), (0.0, 5.0)),
    r(
        "engine.fuel_lhv_mj_per_kg",
        "MJ/kg",
        (35.0, 50.0),
        (10.0, 150.0),
    ),
    r(
        "engine.fuel_cut_min_speed_mps",
        "m/s",
        (0.0, 20.0),
        (0.0, 100.0),
    ),
    r(
        "engine.fuel_cut_min_engine_speed_rpm",
        "rpm",
        (0.0, 3000.0),
        (0.0, 25_000.0),
    ),
    r("engine.fuel_cut_delay_s", "s", (0.0, 10.0), (0.0, 600.0)),
    r("engine.idle_fuel_rate_gps", "g/s", (0.0, 2.0), (0.0, 20.0)),
    r(
        "engine.transient_fuel_g_per_kw",
        "g/kW",
        (0.0, 1.0),
        (0.0, 100.0),
    ),
    count("engine.cylinders", (1.0, 16.0), (1.0, 24.0)),
    r("engine.displacement_l", "L", (0.5, 9.0), (0.05, 30.0)),
    r(
        "engine.peak_torque_nm",
        "N·m",
        (20.0, 10_000.0),
        (1.0, 100_000.0),
    ),
    r(
        "engine.rated_power_kw",
        "kW",
        (20.0, 1200.0),
        (1.0, 10_000.0),
    ),
    r(
        "engine.rated_speed_rpm",
        "rpm",
        (1500.0, 12_000.0),
        (500.0, 25_000.0),
    ),
    r("engine.stroke_mm", "mm", (40.0, 200.0), (10.0, 500.0)),
    r("engine.bore_mm", "mm", (40.0, 200.0), (10.0, 500.0)),
    r(
        "engine.thermal.ambient_temp_c",
        "°C",
        (-30.0, 45.0),
        (-60.0, 60.0),
    ),
    r(
        "engine.thermal.initial_coolant_c",
        "°C",
        (-30.0, 110.0),
        (-60.0, 150.0),
    ),
    r(
        "engine.thermal.thermostat_open_c",
        "°C",
        (60.0, 110.0),
        (0.0, 150.0),
    ),
    r(
        "engine.thermal.thermostat_full_open_c",
        "°C",
        (60.0, 120.0),
        (0.0, 160.0),
    ),
    r(
        "engine.thermal.reference_temp_c",
        "°C",
        (60.0, 110.0),
        (0.0, 150.0),
    ),
    r(
        "engine.thermal.thermal_mass_kj_per_k",
        "kJ/K",
        (5.0, 500.0),
        (0.1, 10_000.0),
    ),
    r(
        "engine.thermal.conductance_closed_w_per_k",
        "W/K",
        (0.0, 1000.0),
        (0.0, 1.0e6),
    ),
    r(
        "engine.thermal.conductance_open_w_per_k",
        "W/K",
        (0.0, 20_000.0),
        (0.0, 1.0e6),
    ),
    r(
        "engine.thermal.displacement_l",
        "L",
        (0.5, 9.0),
        (0.05, 30.0),
    ),
    r(
        "engine.thermal.fmep_hot_kpa",
        "kPa",
        (0.0, 400.0),
        (0.0, 2000.0),
    ),
    // The machine.
    r(
        "machine.rated_power_kw",
        "kW",
        (1.0, 500.0),
        (0.01, 10_000.0),
    ),
    r(
        "machine.peak_torque_nm",
        "N·m",
        (1.0, 1000.0),
        (0.01, 100_000.0),
    ),
    r(
        "machine.max_speed_rpm",
        "rpm",
        (1000.0, 25_000.0),
        (100.0, 100_000.0),
    ),
    r("machine.belt_ratio", "-", (1.0, 5.0), (0.01, 100.0)),
    r("machine.speed_ratio", "-", (0.2, 20.0), (0.01, 100.0)),
    r("machine.axle_ratio", "-", (1.0, 20.0), (0.01, 100.0)),
    // The battery.
    count("battery.cells_in_series", (1.0, 400.0), (1.0, 2000.0)),
    r("battery.capacity_ah", "A·h", (1.0, 500.0), (0.01, 10_000.0)),
    r(
        "battery.current_max_a",
        "A",
        (1.0, 2000.0),
        (0.0, 100_000.0),
    ),
    r(
        "battery.power_discharge_max_kw",
        "kW",
        (0.0, 1000.0),
        (0.0, 10_000.0),
    ),
    r(
        "battery.power_charge_max_kw",
        "kW",
        (0.0, 1000.0),
        (0.0, 10_000.0),
    ),
    r(
        "battery.resistance_discharge_ohm",
        "Ω",
        (1.0e-4, 2.0),
        (1.0e-7, 100.0),
    ),
    r(
        "battery.resistance_charge_ohm",
        "Ω",
        (1.0e-4, 2.0),
        (1.0e-7, 100.0),
    ),
    // The gearbox (an axle ratio or N/V of 0 in the EPA table is refused by
    // the gearbox's own check, "must be > 0").
    r("gearbox.final_drive_ratio", "-", (1.0, 10.0), (0.0, 50.0)),
    r("gearbox.final_drive_ratios", "-", (1.0, 10.0), (0.0, 50.0)),
    r("gearbox.gear_ratios", "-", (0.3, 20.0), (0.0, 100.0)),
    count("gearbox.gears", (1.0, 12.0), (1.0, 20.0)),
    r(
        "gearbox.top_gear_nv_rpm_per_mph",
        "rpm/mph",
        (10.0, 60.0),
        (0.0, 200.0),
    ),
    r("gearbox.machine_step_ratio", "-", (0.2, 20.0), (0.0, 100.0)),
    // The strategy's speeds and times.
    r(
        "strategy.upshift_speeds_kmh",
        "km/h",
        (0.0, 300.0),
        (0.0, 500.0),
    ),
    r(
        "strategy.downshift_speeds_kmh",
        "km/h",
        (0.0, 300.0),
        (0.0, 500.0),
    ),
    r(
        "strategy.em_upshift_speeds_kmh",
        "km/h",
        (0.0, 300.0),
        (0.0, 500.0),
    ),
    r(
        "strategy.em_downshift_speeds_kmh",
        "km/h",
        (0.0, 300.0),
        (0.0, 500.0),
    ),
    r(
        "strategy.upshift_engine_speeds_rpm",
        "rpm",
        (0.0, 12_000.0),
        (0.0, 25_000.0),
    ),
    r(
        "strategy.downshift_engine_speeds_rpm",
        "rpm",
        (0.0, 12_000.0),
        (0.0, 25_000.0),
    ),
    r("strategy.shift_dwell_s", "s", (0.0, 30.0), (0.0, 600.0)),
    r(
        "strategy.ev_power_max_kw",
        "kW",
        (0.0, 500.0),
        (0.0, 10_000.0),
    ),
    // Map CSV columns (every map of a vehicle file).
    r("speed_rpm", "rpm", (0.0, 25_000.0), (-100_000.0, 100_000.0)),
    r(
        "torque_nm",
        "N·m",
        (-5000.0, 5000.0),
        (-100_000.0, 100_000.0),
    ),
    r(
        "torque_max_nm",
        "N·m",
        (0.0, 5000.0),
        (-100_000.0, 100_000.0),
    ),
    r(
        "torque_min_nm",
        "N·m",
        (-5000.0, 0.0),
        (-100_000.0, 100_000.0),
    ),
    r(
        "torque_motoring_nm",
        "N·m",
        (-1000.0, 0.0),
        (-100_000.0, 100_000.0),
    ),
    r("fuel_rate_gps", "g/s", (0.0, 100.0), (0.0, 1000.0)),
    // (A machine map's `efficiency` is checked to lie in (0, 1] by the
    // machine's own loader, with its cell.)
    r("soc", "-", (0.0, 1.0), (0.0, 1.0)),
    r("cell_ocv_v", "V", (1.0, 5.0), (0.0, 10.0)),
    // Cycle CSV columns, and the length of a step between two samples.
    r("time_s", "s", (0.0, 1.0e5), (-1.0e7, 1.0e7)),
    r("speed_kmh", "km/h", (0.0, 250.0), (0.0, 500.0)),
    r("cycle.step_s", "s", (0.05, 10.0), (1.0e-3, 3600.0)),
    // Calibration targets (`--targets`), per km of the test.
    r(
        "combined_co2_g_per_km",
        "g/km",
        (30.0, 600.0),
        (0.0, 5000.0),
    ),
    r("phase_co2_g_per_km", "g/km", (30.0, 1000.0), (0.0, 5000.0)),
];

/// The range of `key`, if it has one.
pub fn find(key: &str) -> Option<&'static Range> {
    RANGES.iter().find(|r| r.key == key)
}

/// What a value is, against its range.
#[derive(Debug, Clone, PartialEq)]
pub enum Verdict {
    Ok,
    /// Inside the hard range, outside the plausible one (the message).
    Implausible(String),
    /// Outside the hard range, not finite, or not whole for a count.
    Refused(String),
}

/// A number for a message: `1e300`, not three hundred digits.
pub fn show(v: f64) -> String {
    let a = v.abs();
    if a != 0.0 && a.is_finite() && !(1e-3..1e7).contains(&a) {
        format!("{v:e}")
    } else {
        format!("{v}")
    }
}

impl Range {
    /// `value` against this range; the messages name the value, the unit
    /// and the range (the caller adds the file and key or line).
    pub fn judge(&self, value: f64) -> Verdict {
        let unit = if self.unit == "-" {
            String::new()
        } else {
            format!(" {}", self.unit)
        };
        let (lo, hi) = self.hard;
        if !value.is_finite() || value < lo || value > hi {
            return Verdict::Refused(format!(
                "{}{unit} is outside the range [{}, {}]{unit} it may take",
                show(value),
                show(lo),
                show(hi)
            ));
        }
        if self.integer && value.fract() != 0.0 {
            return Verdict::Refused(format!(
                "{} is not a whole number (it is a count)",
                show(value)
            ));
        }
        let (plo, phi) = self.plausible;
        if value < plo || value > phi {
            return Verdict::Implausible(format!(
                "{}{unit} is outside the plausible range [{}, {}]{unit}",
                show(value),
                show(plo),
                show(phi)
            ));
        }
        Verdict::Ok
    }
}

/// Checks `value` of `key` (a no-op for a key without a range): an error
/// message when it is refused; a warning `"{context}: {message}"` recorded
/// when it is implausible.
pub fn check(context: &str, key: &str, value: f64) -> Result<(), String> {
    let Some(range) = find(key) else {
        return Ok(());
    };
    match range.judge(value) {
        Verdict::Ok => Ok(()),
        Verdict::Implausible(m) => {
            warn(format!("{context}: {m}"));
            Ok(())
        }
        Verdict::Refused(m) => Err(m),
    }
}

static WARNINGS: Mutex<Vec<String>> = Mutex::new(Vec::new());

/// Records a warning (once: the same text again is not repeated).
pub fn warn(message: String) {
    let mut w = WARNINGS.lock().unwrap_or_else(|p| p.into_inner());
    if w.len() < 1000 && !w.contains(&message) {
        w.push(message);
    }
}

/// The warnings recorded so far, in order, and the list emptied.
pub fn take_warnings() -> Vec<String> {
    std::mem::take(&mut *WARNINGS.lock().unwrap_or_else(|p| p.into_inner()))
}
