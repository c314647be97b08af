//! Synthetic grouped evidence for the trust tests: makes (groups) of
//! vehicles, each vehicle tested once on tests "a" and "b"; the error is
//! linear in x0 with a random effect per make and per vehicle, and noise
//! whose spread grows with x1.

use super::{Evidence, EvidenceRow};
use crate::rng::Rng;

pub struct World {
    pub slope: f64,
    pub make_sd: f64,
    pub vehicle_sd: f64,
}

pub fn world() -> World {
    World {
        slope: 2.0,
        make_sd: 0.8,
        vehicle_sd: 0.5,
    }
}

/// A standard normal (Box–Muller).
pub fn normal(rng: &mut Rng) -> f64 {
    let u1 = rng.next_f64().max(1e-300);
    let u2 = rng.next_f64();
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

impl World {
    pub fn draw(&self, seed: u64, makes: usize, vehicles_per_make: usize) -> Evidence {
        let mut rng = Rng::new(seed);
        let mut rows = Vec::new();
        for g in 0..makes {
            let make_effect = self.make_sd * normal(&mut rng);
            for v in 0..vehicles_per_make {
                let x0 = 4.0 * rng.next_f64() - 2.0;
                let x1 = 4.0 * rng.next_f64() - 2.0;
                let vehicle_effect = self.vehicle_sd * normal(&mut rng);
                for (test, offset) in [("a", -3.0), ("b", 1.0)] {
                    let noise = (0.5 * x1).exp() * normal(&mut rng);
                    rows.push(EvidenceRow {
                        source: 0,
                        vehicle: format!("s{seed} m{g} v{v}"),
                        group: format!("s{seed} m{g}"),
                        test: test.to_string(),
                        numeric: vec![x0, x1],
                        categorical: vec![],
                        error_pct: offset + self.slope * x0 + make_effect + vehicle_effect + noise,
                        mode_reliable: vec![],
                    });
                }
            }
        }
        Evidence {
            numeric_names: vec!["x0".into(), "x1".into()],
            categorical_names: vec![],
            modes: vec![],
            sources: vec!["synthetic".into()],
            error_columns: vec!["error_pct".into()],
            rows,
        }
    }
}
