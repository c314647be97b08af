//! The per-step history of a simulation, stored as columns (one `Vec` per
//! signal), with the unit of each column. The list of columns is written once,
//! in [`trace_columns!`], and generates the per-step record, the column store,
//! the units table and the conversion to Arrow arrays, so they cannot drift
//! apart.

use std::sync::Arc;

use arrow::array::{ArrayRef, BooleanArray, Float64Array, Int32Array, StringArray};
use arrow::datatypes::DataType;

/// Operating mode of a step (thesis table 4.1), from machine current and fuel flow.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
pub enum Mode {
    /// Fuel flow = 0 (machine only, or standstill/coasting with the engine off).
    #[default]
    #[serde(rename = "EV")]
    Ev,
    /// Fuel flow != 0 and machine current != 0.
    #[serde(rename = "HEV")]
    Hev,
    /// Fuel flow != 0 and machine current = 0 (always, for a conventional car).
    #[serde(rename = "ICE")]
    Ice,
}

impl Mode {
    pub const ALL: [Mode; 3] = [Mode::Ev, Mode::Hev, Mode::Ice];

    pub fn as_str(self) -> &'static str {
        match self {
            Mode::Ev => "EV",
            Mode::Hev => "HEV",
            Mode::Ice => "ICE",
        }
    }

    /// Table 4.1 of the thesis. A conventional car (no machine) is in ICE mode
    /// whatever its fuel flow (deceleration fuel cut-off included).
    pub fn classify(em_current_a: f64, fuel_rate_gps: f64, has_machine: bool) -> Mode {
        if !has_machine {
            return Mode::Ice;
        }
        match (em_current_a.abs() > 1e-9, fuel_rate_gps > 0.0) {
            (_, false) => Mode::Ev,
            (true, true) => Mode::Hev,
            (false, true) => Mode::Ice,
        }
    }
}

/// Vehicle state of a step: the six states of thesis figure 4.8.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize)]
#[serde(rename_all = "snake_case")]
pub enum State {
    #[default]
    IceOff,
    IceOn,
    LoadPointShiftCharge,
    PerformanceBoost,
    LoadPointShiftBoost,
    RegenerativeBraking,
}

impl State {
    pub const ALL: [State; 6] = [
        State::IceOff,
        State::IceOn,
        State::LoadPointShiftCharge,
        State::PerformanceBoost,
        State::LoadPointShiftBoost,
        State::RegenerativeBraking,
    ];

    pub fn as_str(self) -> &'static str {
        match self {
            State::IceOff => "ice_off",
            State::IceOn => "ice_on",
            State::LoadPointShiftCharge => "load_point_shift_charge",
            State::PerformanceBoost => "performance_boost",
            State::LoadPointShiftBoost => "load_point_shift_boost",
            State::RegenerativeBraking => "regenerative_braking",
        }
    }
}

/// A column type that converts to an Arrow array.
pub trait ArrowColumn: Sized + PartialEq {
    fn data_type() -> DataType;
    fn to_arrow(values: &[Self]) -> ArrayRef;
    /// Two columns hold the same values. Floats compare by their bits, so a
    /// column that is NaN where a signal is not modelled (`coolant_temp_c`
    /// without `[engine.thermal]`) equals itself: "the identical trace".
    fn identical(a: &[Self], b: &[Self]) -> bool {
        a == b
    }
}

impl ArrowColumn for f64 {
    fn data_type() -> DataType {
        DataType::Float64
    }
    fn to_arrow(values: &[f64]) -> ArrayRef {
        Arc::new(Float64Array::from(values.to_vec()))
    }
    fn identical(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| x.to_bits() == y.to_bits())
    }
}

impl ArrowColumn for i32 {
    fn data_type() -> DataType {
        DataType::Int32
    }
    fn to_arrow(values: &[i32]) -> ArrayRef {
        Arc::new(Int32Array::from(values.to_vec()))
    }
}

impl ArrowColumn for bool {
    fn data_type() -> DataType {
        DataType::Boolean
    }
    fn to_arrow(values: &[bool]) -> ArrayRef {
        Arc::new(BooleanArray::from(values.to_vec()))
    }
}

impl ArrowColumn for Mode {
    fn data_type() -> DataType {
        DataType::Utf8
    }
    fn to_arrow(values: &[Mode]) -> ArrayRef {
        Arc::new(StringArray::from_iter_values(
            values.iter().map(|m| m.as_str()),
        ))
    }
}

impl ArrowColumn for State {
    fn data_type() -> DataType {
        DataType::Utf8
    }
    fn to_arrow(values: &[State]) -> ArrayRef {
        Arc::new(StringArray::from_iter_values(
            values.iter().map(|s| s.as_str()),
        ))
    }
}

macro_rules! trace_columns {
    ($( $(#[doc = $doc:literal])* $name:ident : $ty:ty = $unit:literal ),* $(,)?) => {
        /// One step of a simulation (one row of the trace).
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct StepRecord { $( $(#[doc = $doc])* pub $name: $ty, )* }

        /// A simulation's history, one column per signal. Equality is
        /// column by column with [`ArrowColumn::identical`] (floats by bits).
        #[derive(Debug, Clone, Default)]
        pub struct Trace { $( $(#[doc = $doc])* pub $name: Vec<$ty>, )* }

        impl PartialEq for Trace {
            fn eq(&self, other: &Self) -> bool {
                true $( && <$ty as ArrowColumn>::identical(&self.$name, &other.$name) )*
            }
        }

        impl Trace {
            /// `(column, unit)` in table order.
            pub const COLUMNS: &'static [(&'static str, &'static str)] = &[ $( (stringify!($name), $unit), )* ];

            pub fn with_capacity(n: usize) -> Self {
                Trace { $( $name: Vec::with_capacity(n), )* }
            }

            pub fn push(&mut self, r: &StepRecord) {
                $( self.$name.push(r.$name); )*
            }

            /// The columns of a run's records. Collecting each column in one
            /// pass over the records costs less than pushing every record
            /// onto every column (one capacity check per column and step),
            /// which is what the time loop did.
            pub fn from_records(records: &[StepRecord]) -> Self {
                Trace { $( $name: records.iter().map(|r| r.$name).collect(), )* }
            }

            pub fn record(&self, i: usize) -> StepRecord {
                StepRecord { $( $name: self.$name[i], )* }
            }

            /// Arrow data type of each column, in table order.
            pub fn data_types() -> Vec<(&'static str, DataType)> {
                vec![ $( (stringify!($name), <$ty as ArrowColumn>::data_type()), )* ]
            }

            /// The columns as Arrow arrays, in table order.
            pub fn arrow_columns(&self) -> Vec<(&'static str, ArrayRef)> {
                vec![ $( (stringify!($name), <$ty as ArrowColumn>::to_arrow(&self.$name)), )* ]
            }
        }
    };
}

trace_columns! {
    /// End time of the step.
    t_s: f64 = "s",
    /// Mean speed over the step.
    speed_kmh: f64 = "km/h",
    accel_mps2: f64 = "m/s^2",
    grade_rad: f64 = "rad",
    wheel_force_n: f64 = "N",
    wheel_torque_nm: f64 = "N m",
    wheel_speed_radps: f64 = "rad/s",
    wheel_power_kw: f64 = "kW",
    /// Engine gear, 0 = not engaged.
    gear_ice: i32 = "-",
    /// Machine gear (even), 0 = not engaged.
    gear_em: i32 = "-",
    /// The engine drives through an odd gear (DCT clutch C1).
    clutch_odd: bool = "-",
    /// The engine drives through an even gear (DCT clutch C2).
    clutch_even: bool = "-",
    ice_on: bool = "-",
    ice_speed_rpm: f64 = "rpm",
    /// Brake torque of the engine, accessory load included.
    ice_torque_nm: f64 = "N m",
    ice_power_kw: f64 = "kW",
    fuel_rate_gps: f64 = "g/s",
    /// Fuel used up to the end of the step.
    fuel_cum_g: f64 = "g",
    /// Coolant temperature at the end of the step (NaN without `[engine.thermal]`).
    coolant_temp_c: f64 = "°C",
    em_speed_rpm: f64 = "rpm",
    em_torque_nm: f64 = "N m",
    em_power_mech_kw: f64 = "kW",
    /// Machine power at the DC link (> 0 drawn from the battery).
    em_power_elec_kw: f64 = "kW",
    em_current_a: f64 = "A",
    /// Battery current, discharge positive.
    batt_current_a: f64 = "A",
    batt_voltage_v: f64 = "V",
    /// Battery terminal power (machine + auxiliaries), discharge positive.
    batt_power_kw: f64 = "kW",
    /// State of charge at the end of the step (NaN without a battery).
    soc: f64 = "-",
    /// Friction-brake torque at the wheels (>= 0).
    friction_brake_torque_nm: f64 = "N m",
    friction_brake_power_kw: f64 = "kW",
    /// Gear mesh, clutch slip and torque-converter losses.
    drivetrain_loss_kw: f64 = "kW",
    /// Mechanical accessory power taken from the engine.
    accessory_power_kw: f64 = "kW",
    /// Electrical auxiliary power drawn from the battery.
    aux_power_kw: f64 = "kW",
    mode: Mode = "-",
    state: State = "-",
    demand_met: bool = "-",
    /// An engine or machine map lookup was clamped at the map's edge.
    map_clamped: bool = "-",
}
