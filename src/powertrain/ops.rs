//! The one operating-point solver of the hybrid strategies (`thesis`, `ecms`,
//! `dp`, `shift-map`, and the control set of `controls`): for a step and a
//! candidate gear, the feasible engine/machine torque splits and the losses
//! they book, for every layout. Every strategy builds its [`Decision`]s here,
//! so the gearbox and layout rules and the loss booking that closes the energy
//! balance are written once. What differs between layouts is asked of
//! [`crate::powertrain::layout::Layout`] (the machine's own path to the wheels, its gear for
//! a selected gear, whether it shares the engine's path).
//!
//! - [`ev_in_gear`]: the machine alone drives through a machine gear;
//! - [`regen`] / [`regen_decision`]: braking with the engine off, the machine
//!   regenerating through a machine gear, the friction brakes taking the rest;
//! - [`GearOp`]: the engine in a gear (with a slipping launch clutch below its
//!   minimum speed in 1st), the machine taking the rest of the wheel torque;
//!   its range of engine torques, the split for an engine torque, the split
//!   nearest a target inside the battery window, and the decision with its
//!   mesh and slip losses; [`overrun`]: the engine dragging with its fuel cut
//!   off and the machine regenerating the rest (the only regeneration of a P0).
//!
//! These functions only evaluate component maps (torque limits, fuel rate,
//! electrical power) to rank candidates; the outcome of a step (fuel, battery
//! current, SoC) is still computed by `simulate::step::evaluate`.

use crate::powertrain::battery::Charge;
use crate::powertrain::gearbox::{mesh_loss_kw, source_torque_for_wheel, wheel_torque_from_source};
use crate::powertrain::Powertrain;
use crate::powertrain::{Battery, Machine};
use crate::powertrain::{Decision, Demand};
use crate::units::{radps_to_rpm, rpm_to_radps};

/// Electrical power the machine may draw (> 0) or deliver (< 0) this step,
/// once the auxiliaries have been served: `(min, max)` in kW.
pub fn em_power_window(b: &Battery, soc: f64, h_s: f64, aux_kw: f64) -> (f64, f64) {
    em_power_window_at(b, b.charge(soc), h_s, aux_kw)
}

/// [`em_power_window`] at a charge whose voltage is known.
pub fn em_power_window_at(b: &Battery, charge: Charge, h_s: f64, aux_kw: f64) -> (f64, f64) {
    let (p_min, p_max) = b.power_limits_at(charge, h_s);
    (p_min - aux_kw, p_max - aux_kw)
}

/// Crank torque the mechanical accessories take at `speed_rpm`, N m.
pub fn accessory_torque_nm(power_kw: f64, speed_rpm: f64) -> f64 {
    if power_kw <= 0.0 || speed_rpm <= 0.0 {
        0.0
    } else {
        power_kw * 1000.0 / rpm_to_radps(speed_rpm)
    }
}

/// `first`, then the other gears of `gears` by distance from it (lower first).
pub fn priority(first: u8, gears: &[u8]) -> impl Iterator<Item = u8> + '_ {
    // Sorting by (distance, gear) on evenly spaced gears is: first, then one
    // below, one above, two below, two above, ... (no allocation per step).
    let i0 = gears.iter().position(|&g| g == first).unwrap_or(0) as isize;
    let n = gears.len() as isize;
    std::iter::once(i0)
        .chain((1..n).flat_map(move |d| [i0 - d, i0 + d]))
        .filter(move |&i| i >= 0 && i < n)
        .map(move |i| gears[i as usize])
}

/// Speed of the machine in machine gear `em` on its own path, rpm (`None`
/// when it has none: P0).
#[inline]
pub fn em_speed_on_path(v: &Powertrain, em: u8, wheel_speed_radps: f64) -> Option<f64> {
    v.layout
        .em_path(&v.gearbox, em)
        .map(|(ratio, _)| radps_to_rpm(ratio * wheel_speed_radps))
}

/// True when the machine may turn in machine gear `em` on its own path at
/// this wheel speed.
pub fn machine_fits(v: &Powertrain, m: &Machine, em: u8, wheel_speed_radps: f64) -> bool {
    em != 0 && em_speed_on_path(v, em, wheel_speed_radps).is_some_and(|n| n <= m.speed_max_rpm)
}

/// The machine gear to use with selected gear `g`: the layout's, or 0 when
/// the machine would over-speed on its own path. Where the machine shares
/// the engine's path (P2, P0) it is the layout's gear; [`GearOp::new`] checks
/// its speed, which is the engine's.
pub fn em_gear_at(v: &Powertrain, m: &Machine, g: u8, wheel_speed_radps: f64) -> u8 {
    let em = v.layout.em_gear_for(&v.gearbox, g);
    if v.layout.shared_factor().is_some() || machine_fits(v, m, em, wheel_speed_radps) {
        em
    } else {
        0
    }
}

/// EV drive: the machine alone delivers the wheel torque (>= 0) in machine
/// gear `em`. `None` when the layout has no electric-only path (P0), or the
/// machine would over-speed or lacks the torque; the battery window is the
/// caller's to check (the returned electrical power).
pub fn ev_in_gear(v: &Powertrain, m: &Machine, d: &Demand, em: u8) -> Option<(Decision, f64)> {
    let (ratio, eff) = v.layout.em_path(&v.gearbox, em)?;
    let n_path = radps_to_rpm(ratio * d.wheel_speed_radps);
    let t_path = source_torque_for_wheel(d.wheel_torque_nm, ratio, eff);
    let mut loss = mesh_loss_kw(t_path, rpm_to_radps(n_path), eff);
    // A P2 machine on an automatic drives through its converter, open below
    // lock-up: the machine at the pump point, the converter's loss booked.
    let (n_m, t_m) = match v.layout.shared_factor() {
        Some(_) => match v.gearbox.open_converter(em, n_path, t_path, 0.0, 0.0) {
            Some(p) => {
                loss += converter_loss_kw(p.torque_nm, p.speed_rpm, t_path, n_path);
                (p.speed_rpm, p.torque_nm)
            }
            None => (n_path, t_path),
        },
        None => (n_path, t_path),
    };
    let (_, t_max) = m.torque_limits_nm(n_m);
    if n_m > m.speed_max_rpm {
        return None;
    }
    if t_m > t_max {
        return None;
    }
    let p_e = m.electrical_power(n_m, t_m).power_kw;
    Some((
        Decision {
            gear_em: em,
            em_speed_rpm: n_m,
            em_torque_nm: t_m,
            drivetrain_loss_kw: loss,
            demand_met: true,
            ..Decision::default()
        },
        p_e,
    ))
}

/// Power an open converter dissipates: pump power minus turbine power, kW.
#[inline]
pub fn converter_loss_kw(pump_nm: f64, pump_rpm: f64, turbine_nm: f64, turbine_rpm: f64) -> f64 {
    (pump_nm * rpm_to_radps(pump_rpm) - turbine_nm * rpm_to_radps(turbine_rpm)) / 1000.0
}

/// Braking (wheel torque <= 0) with the engine off: the machine generates
/// `t_m` (<= 0) in machine gear `em` (0 = friction brakes only) and the
/// friction brakes take the rest.
pub fn regen_decision(v: &Powertrain, d: &Demand, em: u8, t_m: f64) -> Decision {
    let path = if em == 0 {
        None
    } else {
        v.layout.em_path(&v.gearbox, em)
    };
    let Some((ratio, eff)) = path else {
        return Decision {
            friction_brake_torque_nm: -d.wheel_torque_nm,
            demand_met: true,
            ..Decision::default()
        };
    };
    let n_m = radps_to_rpm(ratio * d.wheel_speed_radps);
    let t_wheel_em = wheel_torque_from_source(t_m, ratio, eff);
    Decision {
        gear_em: em,
        em_speed_rpm: n_m,
        em_torque_nm: t_m,
        friction_brake_torque_nm: (t_wheel_em - d.wheel_torque_nm).max(0.0),
        drivetrain_loss_kw: mesh_loss_kw(t_m, rpm_to_radps(n_m), eff),
        demand_met: true,
        ..Decision::default()
    }
}

/// The largest regenerative torque (most negative, >= the machine's limit) in
/// machine gear `em` for a braking demand, before the battery is considered,
/// with the machine's speed: `None` without an own path (P0).
pub fn regen_torque_max(v: &Powertrain, m: &Machine, d: &Demand, em: u8) -> Option<(f64, f64)> {
    let (ratio, eff) = v.layout.em_path(&v.gearbox, em)?;
    let n_m = radps_to_rpm(ratio * d.wheel_speed_radps);
    let (t_min, _) = m.torque_limits_nm(n_m);
    Some((
        source_torque_for_wheel(d.wheel_torque_nm, ratio, eff)
            .max(t_min)
            .min(0.0),
        n_m,
    ))
}

/// The machine torque between `t_m` (< 0) and 0 whose electrical power is
/// just inside `p_min_kw` (< 0): bisection, since less torque means less
/// charging power.
pub fn torque_for_charge_limit(m: &Machine, n_m: f64, t_m: f64, p_min_kw: f64) -> f64 {
    let (mut lo, mut hi) = (t_m, 0.0);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if m.electrical_power(n_m, mid).power_kw < p_min_kw {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    hi
}

/// `t_m` (<= 0) backed off until its electrical power fits the charging side
/// of `window`: `None` when no charging is allowed at all.
fn fit_charge(m: &Machine, n_m: f64, t_m: f64, window: (f64, f64)) -> Option<f64> {
    if m.electrical_power(n_m, t_m).power_kw < window.0 {
        if window.0 >= 0.0 {
            return None;
        }
        return Some(torque_for_charge_limit(m, n_m, t_m, window.0));
    }
    Some(t_m)
}

/// Regenerative braking through `regen_gear` (the nearest machine gear the
/// machine may turn in otherwise), limited by machine torque and the battery's
/// charging window; the friction brakes take the rest; engine off. Without a
/// machine gear (P0) only the friction brakes act.
pub fn regen(
    v: &Powertrain,
    m: &Machine,
    window: (f64, f64),
    d: &Demand,
    regen_gear: u8,
    gears: &[u8],
) -> Decision {
    let Some(g) = priority(regen_gear, gears).find(|&g| machine_fits(v, m, g, d.wheel_speed_radps))
    else {
        return regen_decision(v, d, 0, 0.0);
    };
    let (t_m, n_m) = regen_torque_max(v, m, d, g).expect("a machine gear has a path");
    // Charging power limited by the battery (power, current, SoC_max): back off
    // the regenerative torque until the electrical power fits.
    match fit_charge(m, n_m, t_m, window) {
        Some(t_m) => regen_decision(v, d, g, t_m),
        None => regen_decision(v, d, 0, 0.0),
    }
}

/// Braking in overrun: the engine connected in gear `g` with its fuel cut off
/// (dragging at its motoring torque) and the machine regenerating as much of
/// the rest as its torque and the battery's charging window allow, the
/// friction brakes taking what is left. `None` when the engine cannot turn in
/// `g` without slipping, or its drag alone brakes harder than the demand.
pub fn overrun(
    v: &Powertrain,
    m: &Machine,
    window: (f64, f64),
    d: &Demand,
    g: u8,
) -> Option<Decision> {
    let em = em_gear_at(v, m, g, d.wheel_speed_radps);
    if em == 0 && !v.layout.engine_without_machine(g) {
        return None;
    }
    let op = GearOp::new(v, m, d, g, em)?;
    let t_drag = v.engine.torque_motoring_nm(op.ice_speed_rpm);
    if op.slipping || op.wheel_from_engine(t_drag) < d.wheel_torque_nm {
        return None;
    }
    let t_m = op.em_torque_for(t_drag).max(op.em_t_min).min(0.0);
    let t_m = if op.em_gear == 0 {
        0.0
    } else {
        fit_charge(m, op.em_speed_rpm, t_m, window).unwrap_or(0.0)
    };
    Some(op.decision_with(t_drag, t_m, true))
}

/// The machine in machine gear `em_gear` (0 = none) at one step's wheel
/// speed, as far as it does not depend on the engine's gear: on its own path
/// (P2.5, P4) its speed, ratio, efficiency and torque limits; sharing the
/// engine's path (P2, P0) its factor and efficiency (its speed follows the
/// engine's, so [`GearOp`] finds the rest).
#[derive(Debug, Clone, Copy)]
pub struct MachineGear {
    pub em_gear: u8,
    shared: Option<(f64, f64)>,
    side: MachineSide,
}

#[derive(Debug, Clone, Copy)]
enum MachineSide {
    None,
    Own(OwnPath),
    Shared,
}

/// The machine's speed, path and torque limits, and its wheel-side torque
/// range on its own path.
#[derive(Debug, Clone, Copy)]
struct OwnPath {
    speed_rpm: f64,
    ratio: f64,
    eff: f64,
    t_min: f64,
    t_max: f64,
    wm_min: f64,
    wm_max: f64,
}

impl OwnPath {
    const NONE: OwnPath = OwnPath {
        speed_rpm: 0.0,
        ratio: 1.0,
        eff: 1.0,
        t_min: 0.0,
        t_max: 0.0,
        wm_min: 0.0,
        wm_max: 0.0,
    };
}

impl MachineGear {
    pub fn new(v: &Powertrain, m: &Machine, em_gear: u8, wheel_speed_radps: f64) -> MachineGear {
        let shared = match v.layout.shared_factor() {
            Some(k) if em_gear != 0 => Some((k, v.layout.shared_efficiency())),
            _ => None,
        };
        let side = if em_gear == 0 {
            MachineSide::None
        } else if shared.is_some() {
            MachineSide::Shared
        } else {
            let (ratio, eff) = v.layout.em_path(&v.gearbox, em_gear).expect("an own path");
            let speed_rpm = radps_to_rpm(ratio * wheel_speed_radps);
            let (t_min, t_max) = m.torque_limits_nm(speed_rpm);
            MachineSide::Own(OwnPath {
                speed_rpm,
                ratio,
                eff,
                t_min,
                t_max,
                wm_min: wheel_torque_from_source(t_min, ratio, eff),
                wm_max: wheel_torque_from_source(t_max, ratio, eff),
            })
        };
        MachineGear {
            em_gear,
            shared,
            side,
        }
    }
}

/// Engine gear `gear` with the machine in `em_gear` (0 = none) for one step's
/// demand: the engine's speed (a slipping launch clutch in 1st below its
/// minimum speed: the engine at idle, or at its minimum speed when the gear's
/// input already turns faster than idle), and the engine torques for which the
/// machine covers the rest of the wheel torque within its torque limits.
///
/// The machine either has its own path to the wheels (`shared_k == 0`: P2.5
/// through its even gear, P4 through its axle; ratio `ratio_m`, efficiency
/// `eff_m`), or shares the engine's (`shared_k > 0`: P2 at the gearbox input,
/// P0 on the crank through its belt): it turns at `shared_k` times the engine
/// speed and its torque acts as `shared_k * T_m` on the crank side (through
/// the P0 belt's efficiency both ways: [`GearOp::machine_on_crank`]), ahead
/// of the launch clutch (or converter) and the gear mesh.
#[derive(Debug, Clone, Copy)]
pub struct GearOp {
    pub gear: u8,
    pub em_gear: u8,
    pub ice_speed_rpm: f64,
    /// Input-shaft speed of the gear, rad/s (below the engine's when slipping).
    pub input_speed_radps: f64,
    /// A launch clutch slips, or an automatic's converter is open.
    pub slipping: bool,
    /// Gear-input torque over crank-side torque: the open converter's torque
    /// ratio at its pump point, 1 otherwise.
    pub torque_ratio: f64,
    /// Crank torque of the mechanical accessories, N m.
    pub t_acc: f64,
    pub ratio_e: f64,
    pub eff_e: f64,
    pub em_speed_rpm: f64,
    pub ratio_m: f64,
    pub eff_m: f64,
    /// Machine-to-crank factor when the machine shares the engine's path, 0
    /// when it has its own.
    pub shared_k: f64,
    /// Efficiency of that shared connection (the P0 belt's; 1 for P2).
    pub shared_eff: f64,
    /// Crank-side torque (into the launch clutch or converter, after the
    /// accessories) that meets the demand, N m (used when the machine shares
    /// the engine's path).
    pub t_in: f64,
    /// Machine torque limits at its speed (0 without a machine gear).
    pub em_t_min: f64,
    pub em_t_max: f64,
    /// Wheel-side torque range of the machine on its own path.
    pub wm_min: f64,
    pub wm_max: f64,
    /// Engine full-load and minimum-BSFC torque at its speed, and that BSFC (g/kWh).
    pub t_max: f64,
    pub t_opt: f64,
    pub bsfc_opt: f64,
    /// Engine torques (firing, > 0) for which the machine covers the rest of
    /// the wheel torque; empty when `lo > hi`.
    pub lo: f64,
    pub hi: f64,
    pub wheel_torque_nm: f64,
}

impl GearOp {
    /// `None` when the engine cannot turn in `gear` (over-speed, or below its
    /// minimum speed in a gear other than 1st), or the machine, sharing its
    /// path, would over-speed with it.
    pub fn new(v: &Powertrain, m: &Machine, d: &Demand, gear: u8, em_gear: u8) -> Option<GearOp> {
        GearOp::with_machine(
            v,
            m,
            d,
            gear,
            &MachineGear::new(v, m, em_gear, d.wheel_speed_radps),
        )
    }

    /// [`GearOp::new`] with the machine's side of the step already found
    /// (the thesis strategy evaluates every engine gear with one machine gear).
    #[inline]
    pub fn with_machine(
        v: &Powertrain,
        m: &Machine,
        d: &Demand,
        gear: u8,
        mg: &MachineGear,
    ) -> Option<GearOp> {
        let gb = &v.gearbox;
        let e = &v.engine;
        let em_gear = mg.em_gear;
        let n_in = gb.engine_speed_rpm(gear, d.wheel_speed_radps);
        if n_in > e.speed_max_rpm {
            return None;
        }
        if n_in < e.speed_min_rpm && gear != 1 {
            return None;
        }
        let (ratio_e, eff_e) = (gb.engine_ratio(gear), gb.efficiency(gear));
        let t_gear = source_torque_for_wheel(d.wheel_torque_nm, ratio_e, eff_e);
        // An automatic's converter open below lock-up (the same model as the
        // conventional automatic's): the engine at the pump point of the
        // torque the gear needs, the torque multiplied by its ratio.
        let pump = gb.open_converter(gear, n_in, t_gear, e.speed_min_rpm, e.idle_speed_rpm);
        let slipping = pump.is_some() || n_in < e.speed_min_rpm;
        // A slipping clutch needs the engine faster than the gear's input:
        // at idle below it, at the minimum closed-clutch speed above idle.
        let (n_e, torque_ratio, t_in) = if let Some(p) = pump {
            if p.speed_rpm > e.speed_max_rpm {
                return None;
            }
            (p.speed_rpm, t_gear / p.torque_nm, p.torque_nm)
        } else if !slipping {
            (n_in, 1.0, t_gear)
        } else if n_in <= e.idle_speed_rpm {
            (e.idle_speed_rpm, 1.0, t_gear)
        } else {
            (e.speed_min_rpm, 1.0, t_gear)
        };
        let t_max = e.torque_max_nm(n_e);
        let t_acc = accessory_torque_nm(v.aux_mechanical_kw, n_e);
        let (t_opt, bsfc_opt) = e.optimal_torque_within(n_e, t_max);
        let (shared_k, shared_eff) = mg.shared.unwrap_or((0.0, 1.0));
        let own = match mg.side {
            MachineSide::None => OwnPath::NONE,
            MachineSide::Own(own) => own,
            MachineSide::Shared => {
                let n_m = shared_k * n_e;
                if n_m > m.speed_max_rpm {
                    return None;
                }
                let (t_min, t_max) = m.torque_limits_nm(n_m);
                OwnPath {
                    speed_rpm: n_m,
                    t_min,
                    t_max,
                    ..OwnPath::NONE
                }
            }
        };
        let OwnPath {
            speed_rpm: em_speed_rpm,
            ratio: ratio_m,
            eff: eff_m,
            t_min: em_t_min,
            t_max: em_t_max,
            wm_min,
            wm_max,
        } = own;
        let mut op = GearOp {
            gear,
            em_gear,
            ice_speed_rpm: n_e,
            input_speed_radps: ratio_e * d.wheel_speed_radps,
            slipping,
            torque_ratio,
            t_acc,
            ratio_e,
            eff_e,
            em_speed_rpm,
            ratio_m,
            eff_m,
            shared_k,
            shared_eff,
            t_in,
            em_t_min,
            em_t_max,
            wm_min,
            wm_max,
            t_max,
            t_opt,
            bsfc_opt,
            lo: 0.0,
            hi: 0.0,
            wheel_torque_nm: d.wheel_torque_nm,
        };
        if shared_k > 0.0 {
            op.lo = op.engine_for_em_torque(em_t_max).max(t_acc.max(1e-9));
            op.hi = op.engine_for_em_torque(em_t_min).min(t_max);
        } else if pump.is_some() {
            // The pump point holds for the engine delivering the gear's whole
            // torque: a machine on its own path (P4) idles until lock-up.
            op.lo = (t_in + t_acc).max(t_acc.max(1e-9));
            op.hi = (t_in + t_acc).min(t_max);
        } else {
            op.lo = op
                .engine_for_wheel(d.wheel_torque_nm - wm_max)
                .max(t_acc.max(1e-9));
            op.hi = op.engine_for_wheel(d.wheel_torque_nm - wm_min).min(t_max);
        }
        Some(op)
    }

    /// True when some firing engine torque lets the machine cover the rest.
    pub fn feasible(&self) -> bool {
        self.lo <= self.hi
    }

    /// Wheel torque from engine torque `t_e` alone (after the accessories).
    #[inline]
    pub fn wheel_from_engine(&self, t_e: f64) -> f64 {
        wheel_torque_from_source(
            (t_e - self.t_acc) * self.torque_ratio,
            self.ratio_e,
            self.eff_e,
        )
    }

    /// Engine torque that alone puts `t_we` at the wheels.
    #[inline]
    pub fn engine_for_wheel(&self, t_we: f64) -> f64 {
        source_torque_for_wheel(t_we, self.ratio_e, self.eff_e) / self.torque_ratio + self.t_acc
    }

    /// Machine torque that covers the rest of the wheel torque at engine torque `t_e`.
    #[inline]
    pub fn em_torque_for(&self, t_e: f64) -> f64 {
        if self.em_gear == 0 {
            0.0
        } else if self.shared_k > 0.0 {
            source_torque_for_wheel(
                self.t_in - (t_e - self.t_acc),
                self.shared_k,
                self.shared_eff,
            )
        } else {
            source_torque_for_wheel(
                self.wheel_torque_nm - self.wheel_from_engine(t_e),
                self.ratio_m,
                self.eff_m,
            )
        }
    }

    /// Engine torque at which the machine delivers `t_m`.
    pub fn engine_for_em_torque(&self, t_m: f64) -> f64 {
        if self.shared_k > 0.0 {
            self.t_in + self.t_acc - self.machine_on_crank(t_m)
        } else {
            let t_wm = wheel_torque_from_source(t_m, self.ratio_m, self.eff_m);
            self.engine_for_wheel(self.wheel_torque_nm - t_wm)
        }
    }

    /// Crank-side torque of machine torque `t_m` where the machine shares the
    /// engine's path: through its factor and efficiency both ways (eq. 4.1).
    #[inline]
    pub fn machine_on_crank(&self, t_m: f64) -> f64 {
        wheel_torque_from_source(t_m, self.shared_k, self.shared_eff)
    }

    /// The machine's electrical power at engine torque `t_e`, kW.
    #[inline]
    pub fn em_power_kw(&self, m: &Machine, t_e: f64) -> f64 {
        if self.em_gear == 0 {
            0.0
        } else {
            m.electrical_power(self.em_speed_rpm, self.em_torque_for(t_e))
                .power_kw
        }
    }

    /// The engine torque nearest `target` inside `[lo, hi]` whose machine
    /// power fits `window`: `Some((torque, moved_by_the_window))`, `None` when
    /// no torque in the range fits. More engine torque means less machine
    /// power (monotonic), so the window is met by bisection.
    pub fn torque_near(&self, m: &Machine, target: f64, window: (f64, f64)) -> Option<(f64, bool)> {
        if !self.feasible() {
            return None;
        }
        let t_e = target.clamp(self.lo, self.hi);
        let p = self.em_power_kw(m, t_e);
        if p <= window.1 && p >= window.0 {
            return Some((t_e, false));
        }
        let (target_p, mut a, mut b) = if p > window.1 {
            (window.1, t_e, self.hi)
        } else {
            (window.0, self.lo, t_e)
        };
        if (p > window.1 && self.em_power_kw(m, self.hi) > window.1)
            || (p < window.0 && self.em_power_kw(m, self.lo) < window.0)
        {
            return None;
        }
        for _ in 0..60 {
            let mid = 0.5 * (a + b);
            if self.em_power_kw(m, mid) > target_p {
                a = mid;
            } else {
                b = mid;
            }
        }
        Some((if p > window.1 { b } else { a }, true))
    }

    /// Wheel torque the gear delivers at most: engine at full load, machine at
    /// its maximum.
    pub fn deliverable_nm(&self) -> f64 {
        if self.shared_k > 0.0 {
            wheel_torque_from_source(
                (self.t_max - self.t_acc + self.machine_on_crank(self.em_t_max))
                    * self.torque_ratio,
                self.ratio_e,
                self.eff_e,
            )
        } else {
            self.wheel_from_engine(self.t_max) + self.wm_max
        }
    }

    /// The decision for engine torque `t_e`, the machine taking the rest.
    pub fn decision(&self, t_e: f64, demand_met: bool) -> Decision {
        self.decision_with(t_e, self.em_torque_for(t_e), demand_met)
    }

    /// The best-effort decision: engine at full load, machine at its maximum.
    pub fn full_load_decision(&self) -> Decision {
        self.decision_with(self.t_max, self.em_t_max, false)
    }

    /// The decision for engine torque `t_e` and machine torque `t_m`, with the
    /// mesh and clutch-slip losses booked as drivetrain loss. The friction
    /// brakes take any wheel torque beyond the demand (overrun braking).
    pub fn decision_with(&self, t_e: f64, t_m: f64, demand_met: bool) -> Decision {
        let w_e = rpm_to_radps(self.ice_speed_rpm);
        let (n_m, t_m) = if self.em_gear != 0 {
            (self.em_speed_rpm, t_m)
        } else {
            (0.0, 0.0)
        };
        // Torque through the launch clutch (or converter) and the engine's
        // gear: the machine's adds to it when it shares the path; an open
        // converter multiplies it.
        let t_clutch = t_e - self.t_acc + self.machine_on_crank(t_m);
        let t_gear = t_clutch * self.torque_ratio;
        let mut loss = mesh_loss_kw(t_gear, self.input_speed_radps, self.eff_e);
        if self.slipping {
            loss += if self.torque_ratio == 1.0 {
                t_clutch * (w_e - self.input_speed_radps) / 1000.0
            } else {
                (t_clutch * w_e - t_gear * self.input_speed_radps) / 1000.0
            };
        }
        let own_path = self.em_gear != 0 && self.shared_k == 0.0;
        if own_path {
            loss += mesh_loss_kw(t_m, rpm_to_radps(n_m), self.eff_m);
        } else if self.shared_eff != 1.0 {
            // The P0 belt.
            loss += mesh_loss_kw(t_m, rpm_to_radps(n_m), self.shared_eff);
        }
        let friction = if self.wheel_torque_nm < 0.0 {
            let wheel = if own_path {
                self.wheel_from_engine(t_e)
                    + wheel_torque_from_source(t_m, self.ratio_m, self.eff_m)
            } else {
                wheel_torque_from_source(t_gear, self.ratio_e, self.eff_e)
            };
            (wheel - self.wheel_torque_nm).max(0.0)
        } else {
            0.0
        };
        Decision {
            gear_ice: self.gear,
            gear_em: self.em_gear,
            ice_on: true,
            ice_speed_rpm: self.ice_speed_rpm,
            ice_torque_nm: t_e,
            em_speed_rpm: n_m,
            em_torque_nm: t_m,
            friction_brake_torque_nm: friction,
            drivetrain_loss_kw: loss,
            accessory_power_kw: self.t_acc * w_e / 1000.0,
            // `t_max` is the full-load torque at `ice_speed_rpm`, looked up once.
            ice_at_full_load: t_e >= self.t_max - 1e-9,
            demand_met,
            ..Decision::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn priority_starts_with_the_band_gear_then_nearest() {
        assert_eq!(priority(4, &[2, 4, 6]).collect::<Vec<_>>(), vec![4, 2, 6]);
        assert_eq!(priority(2, &[2, 4, 6]).collect::<Vec<_>>(), vec![2, 4, 6]);
        assert_eq!(priority(6, &[2, 4, 6]).collect::<Vec<_>>(), vec![6, 4, 2]);
        assert_eq!(priority(1, &[]).count(), 0);
    }
}
