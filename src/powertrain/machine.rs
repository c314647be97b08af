//! Electric machine: torque limits over speed and an efficiency map over
//! speed x torque (both quadrants). Electrical power at the DC link (thesis
//! eq. 2.8): `P_e = P_m / eta` when motoring, `P_e = P_m * eta` when generating.

use crate::powertrain::interp::{Curve, Map2, MapSlice};
use crate::units::rpm_to_radps;

#[derive(Debug, Clone)]
pub struct Machine {
    /// speed_rpm x torque_nm -> efficiency (0, 1]
    pub efficiency_map: Map2,
    /// speed_rpm -> maximum motoring torque, N m (>= 0)
    pub torque_max: Curve,
    /// speed_rpm -> maximum generating torque, N m (<= 0)
    pub torque_min: Curve,
    /// Highest speed of the torque-limit table, rpm.
    pub speed_max_rpm: f64,
}

/// Electrical power and whether the efficiency lookup was clamped.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Electrical {
    pub power_kw: f64,
    pub clamped: bool,
}

impl Machine {
    /// `torque_max` and `torque_min` must share their speed breakpoints.
    pub fn new(efficiency_map: Map2, torque_max: Curve, torque_min: Curve) -> Self {
        assert_eq!(
            torque_max.x(),
            torque_min.x(),
            "machine torque limits must share their speed axis"
        );
        let speed_max_rpm = torque_max.x_max();
        Machine {
            efficiency_map,
            torque_max,
            torque_min,
            speed_max_rpm,
        }
    }

    /// (minimum, maximum) torque at `speed_rpm`; (0, 0) above the top speed.
    #[inline]
    pub fn torque_limits_nm(&self, speed_rpm: f64) -> (f64, f64) {
        if speed_rpm > self.speed_max_rpm || speed_rpm < 0.0 {
            return (0.0, 0.0);
        }
        // Both limits come from one table, so they share the speed axis.
        let l = self.torque_max.locate(speed_rpm);
        (self.torque_min.eval_at(l), self.torque_max.eval_at(l))
    }

    pub fn peak_torque_nm(&self) -> f64 {
        self.torque_max.max_y()
    }

    /// Electrical power drawn (> 0) or delivered (< 0) at the DC link, kW.
    #[inline]
    pub fn electrical_power(&self, speed_rpm: f64, torque_nm: f64) -> Electrical {
        let p_mech_kw = torque_nm * rpm_to_radps(speed_rpm) / 1000.0;
        if p_mech_kw == 0.0 {
            return Electrical {
                power_kw: 0.0,
                clamped: false,
            };
        }
        let (eta, clamped) = self.efficiency_map.eval(speed_rpm, torque_nm);
        Electrical {
            power_kw: electrical_from_mechanical_kw(p_mech_kw, eta),
            clamped,
        }
    }

    /// The efficiency map at one speed as a slice along torque, over its
    /// torque intervals `first..=last` (into a reused buffer).
    pub fn efficiency_curve_at(
        &self,
        speed_rpm: f64,
        first: usize,
        last: usize,
        into: &mut MapSlice,
    ) {
        into.cut(&self.efficiency_map, speed_rpm, first, last);
    }

    /// [`Machine::electrical_power`] of a non-zero mechanical power read from
    /// a slice of [`Machine::efficiency_curve_at`]: `torque_nm` clamped to
    /// the map's torque axis, `k` the interval it falls in, `p_mech_kw` the
    /// shaft power at that torque. Equal to `electrical_power` to rounding.
    #[inline(always)]
    pub fn electrical_power_on(
        &self,
        curve: &MapSlice,
        k: usize,
        torque_nm: f64,
        p_mech_kw: f64,
    ) -> f64 {
        electrical_from_mechanical_kw(
            p_mech_kw,
            curve.value_in(&self.efficiency_map, k, torque_nm),
        )
    }

    /// Multiplies the torque axis of the map and both torque limits by `k`:
    /// the efficiency at (speed, k·torque) is the original one at (speed,
    /// torque), so the electrical power at k times the torque is k times the
    /// original (the machine's efficiency map is kept, as the engine's BSFC).
    pub fn scale_torque(&mut self, k: f64) {
        self.efficiency_map.scale_y(k);
        self.torque_max.scale_y(k);
        self.torque_min.scale_y(k);
    }
}

/// Electrical power of a mechanical power at efficiency `eta` (clamped to
/// [1e-3, 1]): drawn as `p / eta` when motoring, returned as `p * eta` when
/// generating. The machine's one efficiency rule.
#[inline(always)]
fn electrical_from_mechanical_kw(p_mech_kw: f64, eta: f64) -> f64 {
    let eta = eta.clamp(1e-3, 1.0);
    if p_mech_kw > 0.0 {
        p_mech_kw / eta
    } else {
        p_mech_kw * eta
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A machine with constant efficiency 0.9 and +-200 N m up to 10 000 rpm.
    pub fn toy_machine() -> Machine {
        let speeds = vec![0.0, 5000.0, 10000.0];
        let torques = vec![-200.0, 0.0, 200.0];
        let map = Map2::new(speeds.clone(), torques, vec![0.9; 9], "eff").unwrap();
        let tmax = Curve::new(speeds.clone(), vec![200.0, 200.0, 100.0], "tmax").unwrap();
        let tmin = Curve::new(speeds, vec![-200.0, -200.0, -100.0], "tmin").unwrap();
        Machine::new(map, tmax, tmin)
    }

    #[test]
    fn electrical_power_follows_eq_2_8() {
        let m = toy_machine();
        let w = rpm_to_radps(3000.0);
        let motoring = m.electrical_power(3000.0, 100.0).power_kw;
        assert!((motoring - 100.0 * w / 1000.0 / 0.9).abs() < 1e-12);
        let generating = m.electrical_power(3000.0, -100.0).power_kw;
        assert!((generating + 100.0 * w / 1000.0 * 0.9).abs() < 1e-12);
        assert_eq!(m.electrical_power(0.0, 150.0).power_kw, 0.0);
    }

    #[test]
    fn scaling_torque_keeps_the_efficiency_map_at_scaled_torques() {
        let speeds = vec![0.0, 5000.0, 10000.0];
        let torques: Vec<f64> = vec![-200.0, -50.0, 0.0, 50.0, 200.0];
        let eff: Vec<f64> = speeds
            .iter()
            .flat_map(|n| {
                torques
                    .iter()
                    .map(move |t| 0.7 + 0.2 * (t / 200.0).abs() * (1.0 - n / 2e4))
            })
            .collect();
        let map = Map2::new(speeds.clone(), torques, eff, "eff").unwrap();
        let tmax = Curve::new(speeds.clone(), vec![200.0, 200.0, 100.0], "tmax").unwrap();
        let tmin = Curve::new(speeds, vec![-200.0, -200.0, -100.0], "tmin").unwrap();
        let base = Machine::new(map, tmax, tmin);
        let k = 1.3;
        let mut m = base.clone();
        m.scale_torque(k);
        let (lo, hi) = m.torque_limits_nm(2500.0);
        assert!((lo + 260.0).abs() < 1e-9 && (hi - 260.0).abs() < 1e-9);
        for n in [1000.0, 3000.0, 7000.0] {
            for t in [-150.0, -30.0, 20.0, 120.0] {
                let (a, b) = (
                    base.electrical_power(n, t).power_kw,
                    m.electrical_power(n, k * t).power_kw,
                );
                assert!(
                    (b - k * a).abs() < 1e-12 * a.abs().max(1.0),
                    "{n} rpm {t} N m"
                );
            }
        }
    }

    #[test]
    fn no_torque_above_top_speed() {
        let m = toy_machine();
        assert_eq!(m.torque_limits_nm(10001.0), (0.0, 0.0));
        assert_eq!(m.torque_limits_nm(7500.0), (-150.0, 150.0));
    }
}
