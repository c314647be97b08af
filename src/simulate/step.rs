//! The physics shared by all strategies: a [`Decision`] and the step's demand
//! become one [`StepRecord`] (fuel, machine electrical power, battery current
//! and voltage, next SoC, mode and state).

use crate::powertrain::battery::Charge;
use crate::powertrain::gearbox::{shaft_of, Shaft};
use crate::powertrain::power_split::machines_power_kw;
use crate::powertrain::Powertrain;
use crate::powertrain::{Decision, Demand};
use crate::simulate::trace::{Mode, State, StepRecord};
use crate::units::{rpm_to_radps, KMH_PER_MPS};

#[inline]
pub fn evaluate(
    v: &Powertrain,
    d: &Demand,
    charge: Charge,
    dec: &Decision,
    fuel_cum_g: &mut f64,
) -> StepRecord {
    let mut clamped = false;
    let mut demand_met = dec.demand_met;

    let fuel_rate_gps = if dec.ice_on {
        let f = v.engine.fuel_rate(dec.ice_speed_rpm, dec.ice_torque_nm);
        clamped |= f.clamped;
        f.rate_gps
    } else {
        0.0
    };
    *fuel_cum_g += fuel_rate_gps * d.h_s;

    // Both machines of a power split (the second, MG1, only there).
    let (em_power_elec_kw, em_power_mech_kw) = match &v.machine {
        Some(m) => {
            let (elec, mech, c) = machines_power_kw(m, v.machine2.as_ref(), dec);
            clamped |= c;
            (elec, mech)
        }
        None => (0.0, 0.0),
    };

    let (batt_current_a, batt_voltage_v, batt_power_kw, soc_next, em_current_a, aux_power_kw) =
        match &v.battery {
            Some(b) => {
                let p = em_power_elec_kw + v.aux_electrical_kw;
                match b.step_at(charge, p, d.h_s) {
                    Some(s) => {
                        let em_current = if s.voltage_v > 0.0 {
                            em_power_elec_kw * 1000.0 / s.voltage_v
                        } else {
                            0.0
                        };
                        (
                            s.current_a,
                            s.voltage_v,
                            p,
                            s.soc_next,
                            em_current,
                            v.aux_electrical_kw,
                        )
                    }
                    None => {
                        // Beyond what the battery can deliver: strategies keep out of
                        // this, so reaching it is flagged rather than hidden.
                        demand_met = false;
                        (0.0, charge.ocv_v, 0.0, charge.soc, 0.0, v.aux_electrical_kw)
                    }
                }
            }
            None => (0.0, 0.0, 0.0, f64::NAN, 0.0, 0.0),
        };

    let has_machine = v.machine.is_some();
    let mode = Mode::classify(em_current_a, fuel_rate_gps, has_machine);
    let state = classify_state(d, dec);
    let (clutch_odd, clutch_even) = match dec.gear_ice {
        0 => (false, false),
        g => match shaft_of(g) {
            Shaft::Odd => (true, false),
            Shaft::Even => (false, true),
        },
    };

    StepRecord {
        t_s: d.t_s,
        speed_kmh: d.speed_mps * KMH_PER_MPS,
        accel_mps2: d.accel_mps2,
        grade_rad: d.grade_rad,
        wheel_force_n: d.wheel_force_n,
        wheel_torque_nm: d.wheel_torque_nm,
        wheel_speed_radps: d.wheel_speed_radps,
        wheel_power_kw: d.wheel_power_kw,
        gear_ice: dec.gear_ice as i32,
        gear_em: dec.gear_em as i32,
        clutch_odd,
        clutch_even,
        ice_on: dec.ice_on,
        ice_speed_rpm: if dec.ice_on { dec.ice_speed_rpm } else { 0.0 },
        ice_torque_nm: if dec.ice_on { dec.ice_torque_nm } else { 0.0 },
        ice_power_kw: if dec.ice_on {
            dec.ice_torque_nm * rpm_to_radps(dec.ice_speed_rpm) / 1000.0
        } else {
            0.0
        },
        fuel_rate_gps,
        fuel_cum_g: *fuel_cum_g,
        coolant_temp_c: f64::NAN,
        em_speed_rpm: dec.em_speed_rpm,
        em_torque_nm: dec.em_torque_nm,
        em_power_mech_kw,
        em_power_elec_kw,
        em_current_a,
        batt_current_a,
        batt_voltage_v,
        batt_power_kw,
        soc: soc_next,
        friction_brake_torque_nm: dec.friction_brake_torque_nm,
        friction_brake_power_kw: dec.friction_brake_torque_nm * d.wheel_speed_radps / 1000.0,
        drivetrain_loss_kw: dec.drivetrain_loss_kw,
        accessory_power_kw: if dec.ice_on {
            dec.accessory_power_kw
        } else {
            0.0
        },
        aux_power_kw,
        mode,
        state,
        demand_met,
        map_clamped: clamped,
    }
}

/// The six states of thesis figure 4.8.
fn classify_state(d: &Demand, dec: &Decision) -> State {
    const EPS: f64 = 1e-9;
    if !dec.ice_on {
        if d.wheel_torque_nm < 0.0 && dec.em_torque_nm < -EPS {
            State::RegenerativeBraking
        } else {
            State::IceOff
        }
    } else if dec.em_torque_nm < -EPS {
        State::LoadPointShiftCharge
    } else if dec.em_torque_nm > EPS {
        if dec.ice_at_full_load {
            State::PerformanceBoost
        } else {
            State::LoadPointShiftBoost
        }
    } else {
        State::IceOn
    }
}
