//! Sufficient statistics of a least-squares problem, per fold, in one pass.
//!
//! The LASSO objective on standardised predictors depends on the data only
//! through the sample size, the means, and the cross-products `XᵀX`, `Xᵀy`,
//! `yᵀy` of the centred data. So one pass over the rows that accumulates, for
//! every fold, the sums `Σx`, `Σy`, `ΣxxᵀΣ`, `Σxy`, `Σy²` is enough to
//! standardise and solve every fold's training problem (the sum of the
//! other folds' sums) and to score it on its held-out fold.
//!
//! Numerics: sums of raw values followed by `Σxx − n·x̄x̄` lose digits when a
//! column's mean is large against its spread (a mass of 1500 ± 150 kg). So
//! every value is first shifted by its column's full-data mean; the
//! remaining per-fold means are small and the subtraction is benign.
//! Rows are summed in fixed chunks in parallel and the chunk partial sums
//! are added in chunk order, so the result does not depend on the number of
//! threads.

use rayon::prelude::*;

use super::data::Design;

/// Rows per parallel work item.
const CHUNK: usize = 1 << 15;

/// Sums over a set of rows of the shifted data `x' = x − shift_x`,
/// `y' = y − shift_y`. `sxx` is the full symmetric `p × p` matrix, row-major.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Sums {
    pub n: f64,
    pub sx: Vec<f64>,
    pub sy: f64,
    pub sxx: Vec<f64>,
    pub sxy: Vec<f64>,
    pub syy: f64,
}

/// Means and 1/N (co)variances of a set of rows, from [`Sums`]. Means are in
/// shifted coordinates.
#[derive(Debug, Clone)]
pub(crate) struct Moments {
    pub mean_x: Vec<f64>,
    pub mean_y: f64,
    /// `p × p`, row-major: `Σ(x_j − x̄_j)(x_k − x̄_k) / n`.
    pub cxx: Vec<f64>,
    /// `Σ(x_j − x̄_j)(y − ȳ) / n`.
    pub cxy: Vec<f64>,
    /// `Σ(y − ȳ)² / n`.
    pub cyy: f64,
}

impl Sums {
    pub fn zeros(p: usize) -> Self {
        Sums {
            n: 0.0,
            sx: vec![0.0; p],
            sy: 0.0,
            sxx: vec![0.0; p * p],
            sxy: vec![0.0; p],
            syy: 0.0,
        }
    }

    pub fn p(&self) -> usize {
        self.sx.len()
    }

    pub fn add(&mut self, other: &Sums) {
        self.n += other.n;
        self.sy += other.sy;
        self.syy += other.syy;
        for (a, b) in self.sx.iter_mut().zip(&other.sx) {
            *a += b;
        }
        for (a, b) in self.sxx.iter_mut().zip(&other.sxx) {
            *a += b;
        }
        for (a, b) in self.sxy.iter_mut().zip(&other.sxy) {
            *a += b;
        }
    }

    /// Adds `k` times `other` (a group drawn `k` times by the bootstrap).
    pub fn add_scaled(&mut self, other: &Sums, k: f64) {
        self.n += k * other.n;
        self.sy += k * other.sy;
        self.syy += k * other.syy;
        for (a, b) in self.sx.iter_mut().zip(&other.sx) {
            *a += k * b;
        }
        for (a, b) in self.sxx.iter_mut().zip(&other.sxx) {
            *a += k * b;
        }
        for (a, b) in self.sxy.iter_mut().zip(&other.sxy) {
            *a += k * b;
        }
    }

    /// Means and centred 1/N cross-products. `n` must be positive.
    pub fn moments(&self) -> Moments {
        let p = self.p();
        let n = self.n;
        let mean_x: Vec<f64> = self.sx.iter().map(|s| s / n).collect();
        let mean_y = self.sy / n;
        let mut cxx = vec![0.0; p * p];
        for j in 0..p {
            for k in 0..p {
                cxx[j * p + k] = (self.sxx[j * p + k] - self.sx[j] * mean_x[k]) / n;
            }
        }
        let cxy = (0..p)
            .map(|j| (self.sxy[j] - self.sx[j] * mean_y) / n)
            .collect();
        let cyy = ((self.syy - self.sy * mean_y) / n).max(0.0);
        Moments {
            mean_x,
            mean_y,
            cxx,
            cxy,
            cyy,
        }
    }
}

/// The plain mean of each column of `x` and of `y`: the shift for [`fold_sums`].
pub(crate) fn column_means(d: &Design) -> (Vec<f64>, f64) {
    let n = d.n_rows() as f64;
    let mean = |c: &[f64]| chunked_sum(c, |v| v) / n;
    (d.cols.iter().map(|c| mean(c)).collect(), mean(d.y))
}

/// The sum of `f(v)` over `values`, chunk-wise in parallel and combined in
/// chunk order, so that it is the same bits for any thread count (rayon's
/// own `sum` combines partial sums in an order set by work stealing).
pub(crate) fn chunked_sum(values: &[f64], f: impl Fn(f64) -> f64 + Sync) -> f64 {
    let parts: Vec<f64> = values
        .par_chunks(CHUNK)
        .map(|s| s.iter().map(|&v| f(v)).sum::<f64>())
        .collect();
    parts.iter().sum()
}

/// Sums of the shifted data for each fold `0..k` (`folds[i]` = fold of row i).
pub(crate) fn fold_sums(
    d: &Design,
    shift_x: &[f64],
    shift_y: f64,
    folds: &[usize],
    k: usize,
) -> Vec<Sums> {
    let p = d.n_cols();
    let n = d.n_rows();
    let starts: Vec<usize> = (0..n).step_by(CHUNK).collect();
    let partials: Vec<Vec<Sums>> = starts
        .par_iter()
        .map(|&start| {
            let end = (start + CHUNK).min(n);
            let mut acc = vec![Sums::zeros(p); k];
            let mut xi = vec![0.0; p];
            for i in start..end {
                for j in 0..p {
                    xi[j] = d.cols[j][i] - shift_x[j];
                }
                let yi = d.y[i] - shift_y;
                let s = &mut acc[folds[i]];
                s.n += 1.0;
                s.sy += yi;
                s.syy += yi * yi;
                for j in 0..p {
                    let xj = xi[j];
                    s.sx[j] += xj;
                    s.sxy[j] += xj * yi;
                    let row = &mut s.sxx[j * p..j * p + p];
                    for kk in j..p {
                        row[kk] += xj * xi[kk];
                    }
                }
            }
            acc
        })
        .collect();
    let mut out = vec![Sums::zeros(p); k];
    for chunk in &partials {
        for (o, s) in out.iter_mut().zip(chunk) {
            o.add(s);
        }
    }
    // Only the upper triangle was accumulated: mirror it.
    for s in &mut out {
        for j in 0..p {
            for kk in 0..j {
                s.sxx[j * p + kk] = s.sxx[kk * p + j];
            }
        }
    }
    out
}

/// The sum of all folds' sums except `skip` (`None`: all of them).
pub(crate) fn sum_except(parts: &[Sums], skip: Option<usize>) -> Sums {
    let mut out = Sums::zeros(parts[0].p());
    for (f, s) in parts.iter().enumerate() {
        if Some(f) != skip {
            out.add(s);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Column means and RMS scales are the same bits on one thread and on
    /// several (they were summed with rayon's `sum`, whose combining order
    /// follows work stealing: `select-features` gave other last digits
    /// from run to run on the same database).
    #[test]
    fn chunked_sums_do_not_depend_on_the_thread_count() {
        let n = 20 * CHUNK + 123;
        let mut state = 0x9e37_79b9_7f4a_7c15u64;
        let mut next = || {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            (state >> 11) as f64 / (1u64 << 53) as f64 * 1e3 - 3e2
        };
        let values: Vec<f64> = (0..n).map(|_| next()).collect();
        let on = |threads: usize| {
            rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap()
                .install(|| (chunked_sum(&values, |v| v), chunked_sum(&values, |v| v * v)))
        };
        let one = on(1);
        let sequential: f64 = values.chunks(CHUNK).map(|s| s.iter().sum::<f64>()).sum();
        assert_eq!(one.0.to_bits(), sequential.to_bits());
        for threads in [2, 3, 5, 8] {
            for _ in 0..5 {
                let t = on(threads);
                assert_eq!(
                    (t.0.to_bits(), t.1.to_bits()),
                    (one.0.to_bits(), one.1.to_bits()),
                    "{threads} threads"
                );
            }
        }
    }

    #[test]
    fn moments_match_direct_computation_even_with_a_large_mean() {
        let x0: Vec<f64> = (0..1000).map(|i| 1.0e6 + (i as f64 * 0.37).sin()).collect();
        let x1: Vec<f64> = (0..1000).map(|i| (i as f64 * 0.11).cos()).collect();
        let y: Vec<f64> = x0.iter().zip(&x1).map(|(a, b)| 2.0 * a - b).collect();
        let cols = vec![x0.clone(), x1.clone()];
        let d = Design::new("t", &cols, &y, &["a", "b"]).unwrap();
        let (sx, sy) = column_means(&d);
        let folds: Vec<usize> = (0..1000).map(|i| i % 3).collect();
        let parts = fold_sums(&d, &sx, sy, &folds, 3);
        let m = sum_except(&parts, None).moments();
        let mean0 = x0.iter().sum::<f64>() / 1000.0;
        let var0 = x0.iter().map(|v| (v - mean0).powi(2)).sum::<f64>() / 1000.0;
        assert!((m.cxx[0] - var0).abs() < 1e-12 * var0);
        let mean1 = x1.iter().sum::<f64>() / 1000.0;
        let c01 = x0
            .iter()
            .zip(&x1)
            .map(|(a, b)| (a - mean0) * (b - mean1))
            .sum::<f64>()
            / 1000.0;
        assert!((m.cxx[1] - c01).abs() < 1e-12 && m.cxx[1] == m.cxx[2]);
        assert!((m.mean_x[0] + sx[0] - mean0).abs() < 1e-9);
        // Fold 1 alone has a third of the rows.
        assert_eq!(parts[1].n, 333.0);
        assert_eq!(sum_except(&parts, Some(1)).n, 667.0);
    }
}
