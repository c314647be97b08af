//! The `reliable` verdict by conformal selection (Jin & Candès 2023,
//! "Selection by prediction with conformal p-values", JMLR 24(244)).
//!
//! The null hypothesis of a simulation is "not accurate" (|error| > tol).
//! With the clipped score of Jin & Candès (their eq. 7, V(x, y) = M·1{y > c}
//! − μ̂(x) with M → ∞), where μ̂ is a predicted accuracy — here the
//! *margin* `(tol − |m(x)|) / s(x)`, how many spreads the expected error
//! lies inside the tolerance — the conformal p-value of a candidate with
//! margin μ is
//!
//! ```text
//! p = (1 + #{calibration rows not accurate with margin ≥ μ}) / (n + 1)
//! ```
//!
//! (ties counted against the candidate: U = 1), and Benjamini–Hochberg at
//! level q over a batch of candidates selects a set whose false-reliable
//! rate (false discovery rate) is at most q ([`select`]).
//!
//! A simulation is judged alone, not in a batch, so the verdict is the
//! selection of BH with the calibration rows standing in for the batch:
//! each calibration row's p-value against the others, BH at q over them,
//! and the lowest margin selected is the threshold τ ([`threshold`]); a new
//! simulation is reliable when its margin is at least τ. Since the
//! p-value falls as the margin rises, BH's selection is always "margin ≥ τ̂";
//! τ is where τ̂ settles for a large batch distributed as the calibration
//! rows. The finite-sample guarantee is the batch procedure's; the
//! threshold's false-reliable rate is measured out of fold (`validate`).

/// The conformal p-value of a candidate margin against calibration rows
/// (margin, accurate).
pub fn p_value(margin: f64, calibration: &[(f64, bool)]) -> f64 {
    let against = calibration
        .iter()
        .filter(|(m, accurate)| !accurate && *m >= margin)
        .count();
    (1 + against) as f64 / (calibration.len() + 1) as f64
}

/// Benjamini–Hochberg at level `q`: which p-values are selected.
pub fn benjamini_hochberg(p: &[f64], q: f64) -> Vec<bool> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&a, &b| p[a].total_cmp(&p[b]).then(a.cmp(&b)));
    let mut k_star = 0;
    for (rank, &i) in order.iter().enumerate() {
        if p[i] <= q * (rank + 1) as f64 / m as f64 {
            k_star = rank + 1;
        }
    }
    let cut = if k_star == 0 {
        f64::NEG_INFINITY
    } else {
        q * k_star as f64 / m as f64
    };
    p.iter().map(|&v| v <= cut).collect()
}

/// Conformal selection of a batch of candidate margins (Jin & Candès).
pub fn select(candidates: &[f64], calibration: &[(f64, bool)], q: f64) -> Vec<bool> {
    let p: Vec<f64> = candidates
        .iter()
        .map(|&m| p_value(m, calibration))
        .collect();
    benjamini_hochberg(&p, q)
}

/// The margin threshold of the verdict: BH at `q` over the calibration
/// rows, each against the others; `None` when none is selected (nothing is
/// reliable). Every row is its own unit ([`threshold_grouped`] with one
/// group per row).
pub fn threshold(calibration: &[(f64, bool)], q: f64) -> Option<f64> {
    let groups: Vec<u64> = (0..calibration.len() as u64).collect();
    threshold_grouped(calibration, &groups, q)
}

/// [`threshold`] with whole groups (makes, and so vehicles) as the unit: a
/// row's p-value counts only the rows of *other* groups, as a new car's
/// would (its make is not in the evidence when the statement is checked),
/// so no car's or make's rows are on both sides of its own p-value:
///
/// ```text
/// pⱼ = (1 + #{i : gᵢ ≠ gⱼ, i not accurate, mᵢ ≥ mⱼ}) / (1 + #{i : gᵢ ≠ gⱼ})
/// ```
///
/// Rows of one make share its error (a make effect), so counting a row's
/// own make would make its p-value small exactly where its make happens to
/// be accurate, and the threshold too lenient for a make never seen.
pub fn threshold_grouped(calibration: &[(f64, bool)], groups: &[u64], q: f64) -> Option<f64> {
    let n = calibration.len();
    if n < 2 {
        return None;
    }
    debug_assert_eq!(groups.len(), n);
    let p: Vec<f64> = (0..n)
        .map(|j| {
            let (margin, _) = calibration[j];
            let (mut against, mut others) = (0usize, 0usize);
            for (i, (m, accurate)) in calibration.iter().enumerate() {
                if groups[i] == groups[j] {
                    continue;
                }
                others += 1;
                against += (!accurate && *m >= margin) as usize;
            }
            (1 + against) as f64 / (1 + others) as f64
        })
        .collect();
    let chosen = benjamini_hochberg(&p, q);
    calibration
        .iter()
        .zip(&chosen)
        .filter(|(_, &c)| c)
        .map(|((m, _), _)| *m)
        .min_by(|a, b| a.total_cmp(b))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rng::Rng;

    #[test]
    fn p_values_count_inaccurate_rows_at_least_as_good() {
        let cal = [(3.0, false), (2.0, true), (1.0, false), (0.5, false)];
        assert_eq!(p_value(2.5, &cal), 2.0 / 5.0);
        assert_eq!(p_value(3.5, &cal), 1.0 / 5.0);
        assert_eq!(p_value(0.0, &cal), 4.0 / 5.0);
    }

    #[test]
    fn benjamini_hochberg_by_hand() {
        // Sorted 0.01, 0.02, 0.03, 0.2; q·k/m = 0.025, 0.05, 0.075, 0.1.
        let s = benjamini_hochberg(&[0.2, 0.01, 0.03, 0.02], 0.1);
        assert_eq!(s, vec![false, true, true, true]);
        assert_eq!(benjamini_hochberg(&[0.5, 0.6], 0.1), vec![false, false]);
    }

    /// A synthetic world: each unit has a latent quality z; its margin is a
    /// noisy view of z and it is accurate with probability rising with z.
    fn draw(rng: &mut Rng, n: usize) -> Vec<(f64, bool)> {
        (0..n)
            .map(|_| {
                let z = 4.0 * rng.next_f64() - 2.0;
                let margin = z + 0.7 * (rng.next_f64() - 0.5);
                let accurate = rng.next_f64() < 1.0 / (1.0 + (-2.5 * z).exp());
                (margin, accurate)
            })
            .collect()
    }

    #[test]
    fn batch_selection_holds_its_false_reliable_level() {
        let q = 0.1;
        let (mut fdp_sum, mut selected) = (0.0, 0);
        let seeds = 200;
        for seed in 0..seeds {
            let mut rng = Rng::new(seed);
            let cal = draw(&mut rng, 200);
            let test = draw(&mut rng, 100);
            let margins: Vec<f64> = test.iter().map(|t| t.0).collect();
            let s = select(&margins, &cal, q);
            let r = s.iter().filter(|&&x| x).count();
            let v = s.iter().zip(&test).filter(|(&x, t)| x && !t.1).count();
            selected += r;
            if r > 0 {
                fdp_sum += v as f64 / r as f64;
            }
        }
        let fdr = fdp_sum / seeds as f64;
        // The guarantee is FDR <= q (times the share of nulls); the mean of
        // 200 FDPs has a standard error below 0.01.
        assert!(fdr <= q + 0.02, "FDR {fdr}");
        assert!(
            selected > 100 * seeds as usize / 10,
            "selects something: {selected}"
        );
    }

    #[test]
    fn the_threshold_holds_its_false_reliable_level_on_new_units() {
        let q = 0.1;
        let (mut false_sel, mut sel, mut power_num, mut power_den) = (0usize, 0usize, 0, 0);
        for seed in 0..100 {
            let mut rng = Rng::new(1000 + seed);
            let cal = draw(&mut rng, 300);
            let tau = threshold(&cal, q).expect("selects at q = 0.1");
            for (m, accurate) in draw(&mut rng, 1000) {
                let reliable = m >= tau;
                sel += reliable as usize;
                false_sel += (reliable && !accurate) as usize;
                power_den += accurate as usize;
                power_num += (reliable && accurate) as usize;
            }
        }
        let rate = false_sel as f64 / sel as f64;
        assert!(rate <= q + 0.01, "false-reliable rate {rate}");
        assert!(rate >= q / 3.0, "not needlessly strict: {rate}");
        assert!(power_num as f64 / power_den as f64 > 0.3);
    }

    /// A row's p-value never counts its own make, by hand.
    #[test]
    fn the_grouped_threshold_counts_only_other_makes() {
        // Make 0: margins 3, 2, 1, accurate; make 1: margins 3, 2, 1, not.
        let cal = [
            (3.0, true),
            (2.0, true),
            (1.0, true),
            (3.0, false),
            (2.0, false),
            (1.0, false),
        ];
        let groups = [0, 0, 0, 1, 1, 1];
        // Grouped, each row against the other make's 3 rows: make 0's rows
        // (m = 3, 2, 1) have 1, 2, 3 inaccurate rows at or above them: p =
        // 2/4, 3/4, 4/4; make 1's have none: p = 1/4 each. BH at q = 0.5
        // (q·k/6 = 1/12, 2/12, 3/12, …): k* = 3 (1/4 ≤ 3/12; 2/4 > 4/12),
        // the three rows of p = 1/4, margins 3, 2, 1: τ = 1.
        assert_eq!(threshold_grouped(&cal, &groups, 0.5), Some(1.0));
        // Each row its own unit (i ≠ j): p = 2/6, 3/6, 4/6, 1/6, 2/6, 3/6;
        // sorted 1/6, 2/6, 2/6, 3/6, 3/6, 4/6 against k/12: none selected.
        assert_eq!(threshold(&cal, 0.5), None);
        // One group per row is the ungrouped threshold.
        let own: Vec<u64> = (0..6).collect();
        assert_eq!(threshold_grouped(&cal, &own, 0.5), threshold(&cal, 0.5));
    }

    /// With a make effect (the rows of a make share their accuracy), the
    /// grouped threshold holds its false-reliable level on new makes where
    /// counting a row's own make would not be the unit of the guarantee.
    #[test]
    fn the_grouped_threshold_holds_its_level_on_new_makes() {
        let q = 0.1;
        let (mut false_sel, mut sel) = (0usize, 0usize);
        let draw_makes = |rng: &mut Rng, makes: usize| -> (Vec<(f64, bool)>, Vec<u64>) {
            let (mut cal, mut groups) = (Vec::new(), Vec::new());
            for g in 0..makes {
                let make = 1.5 * (rng.next_f64() - 0.5);
                for _ in 0..6 {
                    let z = 4.0 * rng.next_f64() - 2.0;
                    let margin = z + 0.7 * (rng.next_f64() - 0.5);
                    let accurate = rng.next_f64() < 1.0 / (1.0 + (-2.5 * (z + make)).exp());
                    cal.push((margin, accurate));
                    groups.push(g as u64);
                }
            }
            (cal, groups)
        };
        for seed in 0..100 {
            let mut rng = Rng::new(5000 + seed);
            let (cal, groups) = draw_makes(&mut rng, 40);
            let Some(tau) = threshold_grouped(&cal, &groups, q) else {
                continue;
            };
            let (new, _) = draw_makes(&mut rng, 100);
            for (m, accurate) in new {
                sel += (m >= tau) as usize;
                false_sel += (m >= tau && !accurate) as usize;
            }
        }
        assert!(sel > 0);
        let rate = false_sel as f64 / sel as f64;
        assert!(rate <= q + 0.02, "false-reliable rate on new makes {rate}");
    }

    #[test]
    fn no_accurate_row_no_threshold() {
        let cal: Vec<(f64, bool)> = (0..50).map(|i| (i as f64, false)).collect();
        assert_eq!(threshold(&cal, 0.1), None);
    }
}
