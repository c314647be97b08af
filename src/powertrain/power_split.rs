//! The power-split hybrid (`[machine] position = "power-split"`, Toyota's
//! THS-II class): one planetary gear set with the engine on the carrier, the
//! generator MG1 (`[machine2]`) on the sun and the ring driving the wheels
//! through the final drive, together with the traction machine MG2
//! (`[machine]`) behind its own reduction gear. The set is an
//! electrically variable transmission (e-CVT): the engine speed is free
//! within the machines' speed limits.
//!
//! With `k = Z_ring / Z_sun` (the tooth numbers, or `1 / ρ`):
//!
//! - **Willis**: `ω_sun + k ω_ring = (1 + k) ω_carrier`;
//! - **torque balance** of the massless set (quasi-static):
//!   `T_sun = T_carrier / (1 + k)`, `T_ring = k T_carrier / (1 + k)`, so MG1
//!   holds the sun with `T_mg1 = −T_carrier / (1 + k)` and the engine sends
//!   `k / (1 + k)` of its net torque to the ring; the set itself is lossless
//!   (carrier power = sun power + ring power, to rounding), which is what
//!   makes the per-step energy balance close;
//! - the ring turns at `final_drive_ratio × ω_wheel`; MG2 at
//!   `mg2_ratio × ω_ring`, its torque reaching the ring through its
//!   reduction like a gear (eq. 4.1 both ways, `mg2_efficiency`); the ring's
//!   torque reaches the wheels through the final drive
//!   (`final_drive_efficiency`). Both mesh losses are booked as drivetrain
//!   loss.
//!
//! EV: the engine stands (`ω_carrier = 0`), MG1 turns idle at
//! `ω_sun = −k ω_ring` and must stay within its speed limit; above the
//! speed where it would not, the engine must turn (unfuelled in braking, at
//! the lowest carrier speed that keeps MG1 within its limit).
//!
//! MG1 turns both ways: its limits and efficiency at a negative speed are
//! those at the same speed forwards with the torque reversed (the same
//! mechanical power). Everything here is a pure function of plain values.

use crate::powertrain::engine::Engine;
use crate::powertrain::gearbox::{mesh_loss_kw, source_torque_for_wheel, wheel_torque_from_source};
use crate::powertrain::machine::{Electrical, Machine};
use crate::powertrain::{Decision, Demand};
use crate::units::{radps_to_rpm, rpm_to_radps};

/// The planetary set and the gears around it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanetarySet {
    /// `k = Z_ring / Z_sun` (> 1).
    pub ring_over_sun: f64,
    /// MG2 speed / ring speed (its reduction gear; 1 without one).
    pub mg2_ratio: f64,
    /// Efficiency of MG2's reduction gear, both directions.
    pub mg2_efficiency: f64,
    /// Ring speed / wheel speed.
    pub final_drive_ratio: f64,
    /// Efficiency of the final drive (and the counter gears), both directions.
    pub final_drive_efficiency: f64,
}

impl PlanetarySet {
    /// Sun speed of Willis's equation for a carrier and a ring speed (any
    /// consistent unit).
    #[inline]
    pub fn sun_speed(&self, carrier: f64, ring: f64) -> f64 {
        let k = self.ring_over_sun;
        (1.0 + k) * carrier - k * ring
    }

    /// Carrier speed for a sun and a ring speed.
    #[inline]
    pub fn carrier_speed(&self, sun: f64, ring: f64) -> f64 {
        let k = self.ring_over_sun;
        (sun + k * ring) / (1.0 + k)
    }

    /// `ω_sun + k ω_ring − (1 + k) ω_carrier` (zero on the set's manifold).
    pub fn willis_residual(&self, sun: f64, carrier: f64, ring: f64) -> f64 {
        let k = self.ring_over_sun;
        sun + k * ring - (1.0 + k) * carrier
    }

    /// MG1's torque holding the sun against a net carrier torque.
    #[inline]
    pub fn mg1_torque_for_carrier(&self, carrier_torque_nm: f64) -> f64 {
        -carrier_torque_nm / (1.0 + self.ring_over_sun)
    }

    /// The ring torque a net carrier torque gives (MG1 holding the sun).
    #[inline]
    pub fn ring_torque_from_carrier(&self, carrier_torque_nm: f64) -> f64 {
        self.ring_over_sun * carrier_torque_nm / (1.0 + self.ring_over_sun)
    }

    /// Ring speed at a wheel speed, rad/s.
    #[inline]
    pub fn ring_speed_radps(&self, wheel_speed_radps: f64) -> f64 {
        self.final_drive_ratio * wheel_speed_radps
    }

    /// The carrier speeds (rad/s) at which the sun turns within
    /// `±sun_max_radps` for a ring speed.
    pub fn carrier_range_radps(&self, ring_radps: f64, sun_max_radps: f64) -> (f64, f64) {
        (
            self.carrier_speed(-sun_max_radps, ring_radps),
            self.carrier_speed(sun_max_radps, ring_radps),
        )
    }
}

/// A machine's electrical power at a signed speed: backwards it is the
/// forward machine with the torque reversed (same mechanical power).
#[inline]
pub fn signed_electrical(m: &Machine, speed_rpm: f64, torque_nm: f64) -> Electrical {
    if speed_rpm >= 0.0 {
        m.electrical_power(speed_rpm, torque_nm)
    } else {
        m.electrical_power(-speed_rpm, -torque_nm)
    }
}

/// A machine's torque limits at a signed speed (`None` beyond its top speed).
#[inline]
pub fn signed_limits(m: &Machine, speed_rpm: f64) -> Option<(f64, f64)> {
    if speed_rpm.abs() > m.speed_max_rpm {
        return None;
    }
    let (lo, hi) = m.torque_limits_nm(speed_rpm.abs());
    Some(if speed_rpm >= 0.0 {
        (lo, hi)
    } else {
        (-hi, -lo)
    })
}

fn partial(n2: f64, t2: f64, n1: f64, t1: f64) -> Decision {
    Decision {
        em_speed_rpm: n2,
        em_torque_nm: t2,
        em2_speed_rpm: n1,
        em2_torque_nm: t1,
        ..Decision::default()
    }
}

/// The machines' electrical power at the DC link (kW, > 0 drawn) and
/// mechanical power (kW) of a decision, and whether a map lookup clamped:
/// the one sum `simulate::step::evaluate` and the power-split strategies
/// both use, in the same order (the first machine, then the second), so a
/// strategy's predicted SoC is the trace's bit for bit. Without a second
/// machine it is the first machine's alone.
#[inline]
pub fn machines_power_kw(m: &Machine, m2: Option<&Machine>, dec: &Decision) -> (f64, f64, bool) {
    let (mut elec, mut mech, mut clamped) = if dec.em_torque_nm != 0.0 {
        let e = m.electrical_power(dec.em_speed_rpm, dec.em_torque_nm);
        (
            e.power_kw,
            dec.em_torque_nm * rpm_to_radps(dec.em_speed_rpm) / 1000.0,
            e.clamped,
        )
    } else {
        (0.0, 0.0, false)
    };
    if let Some(m2) = m2 {
        if dec.em2_torque_nm != 0.0 {
            let e = signed_electrical(m2, dec.em2_speed_rpm, dec.em2_torque_nm);
            elec += e.power_kw;
            mech += dec.em2_torque_nm * rpm_to_radps(dec.em2_speed_rpm) / 1000.0;
            clamped |= e.clamped;
        }
    }
    (elec, mech, clamped)
}

/// The engine's efficient line: for each brake power, the speed at which the
/// engine burns least (on its own fuel map, inside its full-load curve),
/// made non-decreasing in power. A power-split's controller runs the engine
/// along it.
#[derive(Debug, Clone, PartialEq)]
pub struct EfficientLine {
    pub power_kw: Vec<f64>,
    pub speed_rpm: Vec<f64>,
}

impl EfficientLine {
    /// The line of `engine` on `n_power` power levels between 0 and its peak
    /// power, each searched over `n_speed` speeds of its range.
    pub fn of(engine: &Engine, n_power: usize, n_speed: usize) -> EfficientLine {
        let (n_lo, n_hi) = (engine.speed_min_rpm, engine.speed_max_rpm);
        let speeds: Vec<f64> = (0..n_speed)
            .map(|i| n_lo + (n_hi - n_lo) * i as f64 / (n_speed - 1) as f64)
            .collect();
        let p_max = speeds
            .iter()
            .map(|&n| engine.torque_max_nm(n) * rpm_to_radps(n) / 1000.0)
            .fold(0.0f64, f64::max);
        let mut power_kw = Vec::with_capacity(n_power);
        let mut speed_rpm = Vec::with_capacity(n_power);
        for j in 0..n_power {
            let p = p_max * j as f64 / (n_power - 1) as f64;
            let mut best = (f64::INFINITY, n_lo);
            for &n in &speeds {
                let t = p * 1000.0 / rpm_to_radps(n);
                if t > engine.torque_max_nm(n) + 1e-9 {
                    continue;
                }
                let f = engine.fuel_rate(n, t.max(1e-6)).rate_gps;
                if f < best.0 - 1e-12 {
                    best = (f, n);
                }
            }
            let prev = speed_rpm.last().copied().unwrap_or(n_lo);
            power_kw.push(p);
            speed_rpm.push(best.1.max(prev));
        }
        EfficientLine {
            power_kw,
            speed_rpm,
        }
    }

    pub fn power_max_kw(&self) -> f64 {
        self.power_kw.last().copied().unwrap_or(0.0)
    }

    /// The line's speed at a power (clamped to the line's ends).
    pub fn speed_at(&self, p_kw: f64) -> f64 {
        let p = &self.power_kw;
        if p_kw <= p[0] {
            return self.speed_rpm[0];
        }
        let n = p.len();
        if p_kw >= p[n - 1] {
            return self.speed_rpm[n - 1];
        }
        let step = p[1] - p[0];
        let i = (((p_kw - p[0]) / step) as usize).min(n - 2);
        let w = (p_kw - p[i]) / (p[i + 1] - p[i]);
        self.speed_rpm[i] + w * (self.speed_rpm[i + 1] - self.speed_rpm[i])
    }
}

/// One step's operating point of the set: the decision, and the two
/// machines' electrical power at the DC link (kW, > 0 drawn; auxiliaries
/// not included).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SplitPoint {
    pub decision: Decision,
    pub p_elec_kw: f64,
    /// Engine fuel rate of the point (g/s, before the engine-state corrections).
    pub fuel_gps: f64,
}

/// What one step asks of the set, computed once per step: ring speed and
/// torque, the machines' speeds and limits.
#[derive(Debug, Clone, Copy)]
pub struct SplitStep<'a> {
    pub set: PlanetarySet,
    pub engine: &'a Engine,
    pub mg1: &'a Machine,
    pub mg2: &'a Machine,
    pub aux_mechanical_kw: f64,
    pub demand: Demand,
    pub ring_radps: f64,
    /// Ring torque that meets the wheel torque through the final drive.
    pub ring_torque_nm: f64,
    pub mg2_speed_rpm: f64,
    /// MG2's torque limits (None: over speed).
    pub mg2_limits: Option<(f64, f64)>,
    /// The engine speeds (rpm) that keep MG1 within its speed limit.
    pub carrier_range_rpm: (f64, f64),
}

impl<'a> SplitStep<'a> {
    pub fn new(
        set: PlanetarySet,
        engine: &'a Engine,
        mg1: &'a Machine,
        mg2: &'a Machine,
        aux_mechanical_kw: f64,
        d: &Demand,
    ) -> SplitStep<'a> {
        let ring_radps = set.ring_speed_radps(d.wheel_speed_radps);
        let ring_torque_nm = source_torque_for_wheel(
            d.wheel_torque_nm,
            set.final_drive_ratio,
            set.final_drive_efficiency,
        );
        let mg2_speed_rpm = radps_to_rpm(set.mg2_ratio * ring_radps);
        let (c_lo, c_hi) = set.carrier_range_radps(ring_radps, rpm_to_radps(mg1.speed_max_rpm));
        SplitStep {
            set,
            engine,
            mg1,
            mg2,
            aux_mechanical_kw,
            demand: *d,
            ring_radps,
            ring_torque_nm,
            mg2_speed_rpm,
            mg2_limits: signed_limits(mg2, mg2_speed_rpm),
            carrier_range_rpm: (radps_to_rpm(c_lo), radps_to_rpm(c_hi)),
        }
    }

    /// MG1's (sun's) speed at an engine speed, rpm.
    #[inline]
    pub fn mg1_speed_rpm(&self, engine_rpm: f64) -> f64 {
        radps_to_rpm(
            self.set
                .sun_speed(rpm_to_radps(engine_rpm), self.ring_radps),
        )
    }

    /// True when the engine may stand: MG1 idles within its speed limit.
    #[inline]
    pub fn engine_may_stop(&self) -> bool {
        self.carrier_range_rpm.0 <= 0.0
    }

    /// The firing engine's speed range this step: its own range within the
    /// carrier range MG1's speed limit allows (`None` when empty).
    pub fn engine_speed_range_rpm(&self) -> Option<(f64, f64)> {
        let lo = self.engine.speed_min_rpm.max(self.carrier_range_rpm.0);
        let hi = self.engine.speed_max_rpm.min(self.carrier_range_rpm.1);
        (lo <= hi).then_some((lo, hi))
    }

    /// MG2's torque for a torque it must put on the ring.
    #[inline]
    fn mg2_torque_for_ring(&self, ring_nm: f64) -> f64 {
        source_torque_for_wheel(ring_nm, self.set.mg2_ratio, self.set.mg2_efficiency)
    }

    /// The point with the engine at `engine_rpm` (0: standing) giving brake
    /// torque `engine_nm` (accessories included; fuelled when `fired`), MG1
    /// holding the sun and MG2 giving the rest of the ring torque; in
    /// braking, MG2's torque is at most `mg2_regen_nm` (≤ 0) deep and the
    /// friction brakes take the rest. `None` when a machine or the engine is
    /// outside its limits. The battery window is the caller's.
    pub fn point(
        &self,
        engine_rpm: f64,
        engine_nm: f64,
        fired: bool,
        mg2_regen_nm: Option<f64>,
    ) -> Option<SplitPoint> {
        let set = &self.set;
        let running = engine_rpm > 0.0;
        let (t_acc, t_carrier) = if running {
            let t_acc =
                crate::powertrain::ops::accessory_torque_nm(self.aux_mechanical_kw, engine_rpm);
            (t_acc, engine_nm - t_acc)
        } else {
            (0.0, 0.0)
        };
        let n_mg1 = self.mg1_speed_rpm(engine_rpm);
        let (g_lo, g_hi) = signed_limits(self.mg1, n_mg1)?;
        let t_mg1 = set.mg1_torque_for_carrier(t_carrier);
        if t_mg1 < g_lo - 1e-9 || t_mg1 > g_hi + 1e-9 {
            return None;
        }
        let (m_lo, m_hi) = self.mg2_limits?;
        let ring_e = set.ring_torque_from_carrier(t_carrier);
        let mut t_mg2 = self.mg2_torque_for_ring(self.ring_torque_nm - ring_e);
        let braking = self.demand.wheel_torque_nm < 0.0;
        if braking {
            // The machine may brake less than asked; the friction brakes
            // take the rest. It never drives in braking.
            let floor = mg2_regen_nm.unwrap_or(m_lo).max(m_lo);
            t_mg2 = t_mg2.max(floor).min(0.0);
        }
        if t_mg2 < m_lo - 1e-9 || t_mg2 > m_hi + 1e-9 {
            return None;
        }
        self.assemble(
            engine_rpm, engine_nm, fired, t_acc, t_carrier, n_mg1, t_mg1, t_mg2,
        )
    }

    /// The point of a traction step the set cannot meet: the engine at
    /// `engine_rpm` / `engine_nm` (firing), MG2 at `mg2_fraction` of its
    /// motoring limit; the wheels get less than asked (`demand_met = false`),
    /// every component inside its limits. `None` when MG1 cannot hold the
    /// engine there.
    pub fn saturated(
        &self,
        engine_rpm: f64,
        engine_nm: f64,
        mg2_fraction: f64,
    ) -> Option<SplitPoint> {
        let set = &self.set;
        let t_acc = crate::powertrain::ops::accessory_torque_nm(self.aux_mechanical_kw, engine_rpm);
        let t_carrier = engine_nm - t_acc;
        let n_mg1 = self.mg1_speed_rpm(engine_rpm);
        let (g_lo, g_hi) = signed_limits(self.mg1, n_mg1)?;
        let t_mg1 = set.mg1_torque_for_carrier(t_carrier);
        if t_mg1 < g_lo - 1e-9 || t_mg1 > g_hi + 1e-9 {
            return None;
        }
        let (_, m_hi) = self.mg2_limits?;
        let mut p = self.assemble(
            engine_rpm,
            engine_nm,
            true,
            t_acc,
            t_carrier,
            n_mg1,
            t_mg1,
            m_hi * mg2_fraction.clamp(0.0, 1.0),
        )?;
        p.decision.demand_met = false;
        Some(p)
    }

    /// Everything at rest but the wheels: the engine standing, MG1 idling at
    /// its Willis speed, MG2 turning unloaded, the friction brakes holding a
    /// braking demand (a traction demand unmet).
    pub fn at_rest(&self) -> Decision {
        Decision {
            em_speed_rpm: self.mg2_speed_rpm,
            em2_speed_rpm: self.mg1_speed_rpm(0.0),
            friction_brake_torque_nm: (-self.demand.wheel_torque_nm).max(0.0),
            demand_met: self.demand.wheel_torque_nm <= 0.0,
            ..Decision::default()
        }
    }

    /// The decision of a checked operating point; MG2's torque given.
    #[allow(clippy::too_many_arguments)]
    fn assemble(
        &self,
        engine_rpm: f64,
        engine_nm: f64,
        fired: bool,
        t_acc: f64,
        t_carrier: f64,
        n_mg1: f64,
        t_mg1: f64,
        t_mg2: f64,
    ) -> Option<SplitPoint> {
        let set = &self.set;
        let running = engine_rpm > 0.0;
        let w_e = rpm_to_radps(engine_rpm);
        let braking = self.demand.wheel_torque_nm < 0.0;
        let ring_e = set.ring_torque_from_carrier(t_carrier);
        let w_mg2 = rpm_to_radps(self.mg2_speed_rpm);
        let ring_mg2 = wheel_torque_from_source(t_mg2, set.mg2_ratio, set.mg2_efficiency);
        let ring = ring_e + ring_mg2;
        let fd = set.final_drive_ratio;
        let eta_fd = set.final_drive_efficiency;
        let loss = mesh_loss_kw(ring, self.ring_radps, eta_fd)
            + mesh_loss_kw(t_mg2, w_mg2, set.mg2_efficiency);
        let wheel = wheel_torque_from_source(ring, fd, eta_fd);
        let friction = if braking {
            let f = wheel - self.demand.wheel_torque_nm;
            if f < -1e-9 {
                return None;
            }
            f.max(0.0)
        } else {
            0.0
        };
        let p_elec = machines_power_kw(
            self.mg2,
            Some(self.mg1),
            &partial(self.mg2_speed_rpm, t_mg2, n_mg1, t_mg1),
        )
        .0;
        let fuel_gps = if running && fired {
            self.engine.fuel_rate(engine_rpm, engine_nm).rate_gps
        } else {
            0.0
        };
        let t_max = if running {
            self.engine.torque_max_nm(engine_rpm)
        } else {
            0.0
        };
        Some(SplitPoint {
            decision: Decision {
                gear_ice: 0,
                gear_em: 0,
                ice_on: running,
                ice_speed_rpm: engine_rpm,
                ice_torque_nm: if running { engine_nm } else { 0.0 },
                em_speed_rpm: self.mg2_speed_rpm,
                em_torque_nm: t_mg2,
                em2_speed_rpm: n_mg1,
                em2_torque_nm: t_mg1,
                friction_brake_torque_nm: friction,
                drivetrain_loss_kw: loss,
                accessory_power_kw: t_acc * w_e / 1000.0,
                ice_at_full_load: running && fired && engine_nm >= t_max - 1e-9,
                demand_met: true,
            },
            p_elec_kw: p_elec,
            fuel_gps,
        })
    }

    /// Engine standing, MG2 alone (traction) or regenerating down to
    /// `mg2_regen_nm` (braking); `None` when MG1 would over-speed or MG2
    /// cannot.
    pub fn ev(&self, mg2_regen_nm: Option<f64>) -> Option<SplitPoint> {
        if !self.engine_may_stop() {
            return None;
        }
        self.point(0.0, 0.0, false, mg2_regen_nm)
    }

    /// Braking with the engine turning unfuelled at the slowest speed MG1's
    /// limit allows (when it may not stand), dragging at its motoring torque.
    pub fn spinning_unfuelled(&self, mg2_regen_nm: Option<f64>) -> Option<SplitPoint> {
        let n = self.carrier_range_rpm.0.max(1.0);
        let drag = self.engine.torque_motoring_nm(n);
        self.point(n, drag, false, mg2_regen_nm)
    }

    /// The firing engine at brake power `p_kw` on the efficient line, its
    /// speed held inside this step's range (the torque then follows from the
    /// power, never above full load).
    pub fn on_line(&self, line: &EfficientLine, p_kw: f64) -> Option<SplitPoint> {
        let (lo, hi) = self.engine_speed_range_rpm()?;
        let n = line.speed_at(p_kw).clamp(lo, hi);
        let t = (p_kw * 1000.0 / rpm_to_radps(n)).min(self.engine.torque_max_nm(n));
        self.point(n, t.max(0.0), true, None)
    }

    /// Power at the ring the demand needs, kW (for the rule-based controller).
    pub fn ring_power_kw(&self) -> f64 {
        self.ring_torque_nm * self.ring_radps / 1000.0
    }

    /// MG2's deepest regenerative torque whose electrical power stays at or
    /// above `p_min_kw` (≤ 0) on its own; bisection like `ops`.
    pub fn mg2_regen_limit(&self, p_min_kw: f64) -> f64 {
        let Some((m_lo, _)) = self.mg2_limits else {
            return 0.0;
        };
        let n = self.mg2_speed_rpm;
        if self.mg2.electrical_power(n, m_lo).power_kw >= p_min_kw {
            return m_lo;
        }
        if p_min_kw >= 0.0 {
            return 0.0;
        }
        crate::powertrain::ops::torque_for_charge_limit(self.mg2, n, m_lo, p_min_kw)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn prius_set() -> PlanetarySet {
        PlanetarySet {
            ring_over_sun: 78.0 / 30.0,
            mg2_ratio: 2.636,
            mg2_efficiency: 0.97,
            final_drive_ratio: 3.267,
            final_drive_efficiency: 0.97,
        }
    }

    #[test]
    fn willis_holds_for_speeds_it_gives() {
        let s = prius_set();
        for (c, r) in [(200.0, 100.0), (0.0, 300.0), (150.0, 0.0)] {
            let sun = s.sun_speed(c, r);
            assert!(s.willis_residual(sun, c, r).abs() < 1e-12);
            assert!((s.carrier_speed(sun, r) - c).abs() < 1e-12);
        }
        // Engine standing: the sun turns backwards k times the ring.
        assert!((s.sun_speed(0.0, 100.0) + 260.0).abs() < 1e-12);
    }

    #[test]
    fn the_set_splits_power_without_loss() {
        let s = prius_set();
        let (t_c, w_c, w_r) = (100.0, 250.0, 180.0);
        let w_s = s.sun_speed(w_c, w_r);
        let t_mg1 = s.mg1_torque_for_carrier(t_c);
        let t_r = s.ring_torque_from_carrier(t_c);
        // 30/108 of the carrier torque on the sun, 78/108 on the ring.
        assert!((t_mg1 + 100.0 * 30.0 / 108.0).abs() < 1e-12);
        assert!((t_r - 100.0 * 78.0 / 108.0).abs() < 1e-12);
        let balance = t_c * w_c + t_mg1 * w_s - t_r * w_r;
        assert!(balance.abs() < 1e-9, "{balance}");
    }
}
