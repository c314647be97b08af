//! Least squares by a tall-skinny QR (TSQR), fold by fold.
//!
//! For the augmented matrix `M = [1, x_1/d_1, …, x_p/d_p, y]` of a set of
//! rows, the triangular factor `R` of `M = QR` holds the whole least-squares
//! problem: with `A` the first `p+1` columns,
//!
//! * the coefficients solve `R_AA·β = R_Ay` (back-substitution);
//! * the residual sum of squares is `R_yy²`;
//! * the total sum of squares about the mean is `Σ_{i≥1} R_iy²` (row 0 is
//!   the projection on the intercept column);
//! * `(AᵀA)⁻¹ = R_AA⁻¹·R_AA⁻ᵀ` gives the coefficients' variances.
//!
//! `R` of a stack of row blocks is the `R` of the stacked blocks' `R`s, so the
//! rows are factorised in fixed chunks in parallel (Householder QR, nalgebra),
//! each fold's chunks are combined into the fold's `R`, and any union of folds
//! — a training set, or all rows — costs one more tiny QR. One pass over the
//! data serves all k training fits and the full-data fit, with the
//! numerical behaviour of a QR solve (no normal equations are formed).
//!
//! Each regressor is divided by its root mean square `d_j` first, so that the
//! diagonal of `R` is comparable across columns: a column is rank-deficient
//! when `|R_jj| ≤ RANK_TOL · max_i |R_ii|`, i.e. when what is left of it after
//! projecting out the intercept and the columns before it is below `RANK_TOL`
//! of its own size. The coefficients are scaled back afterwards.

use nalgebra::DMatrix;
use rayon::prelude::*;

use crate::error::{Error, Result};

use super::data::Design;

/// Rows per parallel QR block.
const CHUNK: usize = 4096;

/// Relative size of an `R` diagonal entry below which its column is taken as
/// a linear combination of the intercept and the columns before it.
pub(crate) const RANK_TOL: f64 = 1e-10;

/// Root mean square of each regressor column (1 for an all-zero column).
pub(crate) fn rms_scales(d: &Design) -> Vec<f64> {
    let n = d.n_rows() as f64;
    d.cols
        .iter()
        .map(|c| {
            let ss = crate::regression::gram::chunked_sum(c, |v| v * v);
            let rms = (ss / n).sqrt();
            if rms > 0.0 {
                rms
            } else {
                1.0
            }
        })
        .collect()
}

/// The equilibration scales of the regressors for a least-squares fit; an
/// all-zero column is an error naming it.
pub(crate) fn column_scales(d: &Design, context: &str) -> Result<Vec<f64>> {
    if let Some(j) = d.cols.iter().position(|c| c.iter().all(|&v| v == 0.0)) {
        return Err(Error::invalid(
            context,
            format!(
                "column `{}` is constant (all zero): it adds nothing to the intercept",
                d.names[j]
            ),
        ));
    }
    Ok(rms_scales(d))
}

/// `R` of the QR decomposition of `M` stacked from blocks (each already
/// upper-trapezoidal, or raw rows).
fn qr_r(blocks: &[&DMatrix<f64>], q: usize) -> DMatrix<f64> {
    let total: usize = blocks.iter().map(|b| b.nrows()).sum();
    let mut m = DMatrix::<f64>::zeros(total, q);
    let mut at = 0;
    for b in blocks {
        m.view_mut((at, 0), (b.nrows(), q)).copy_from(*b);
        at += b.nrows();
    }
    m.qr().r()
}

/// `R` of `M` restricted to `rows` (any order), computed chunk-wise in
/// parallel and combined in chunk order (deterministic).
pub(crate) fn r_of_rows(d: &Design, scale: &[f64], rows: &[usize]) -> DMatrix<f64> {
    let p = d.n_cols();
    let q = p + 2;
    let blocks: Vec<DMatrix<f64>> = rows
        .par_chunks(CHUNK)
        .map(|idx| {
            let m = DMatrix::from_fn(idx.len(), q, |i, j| {
                let r = idx[i];
                if j == 0 {
                    1.0
                } else if j <= p {
                    d.cols[j - 1][r] / scale[j - 1]
                } else {
                    d.y[r]
                }
            });
            m.qr().r()
        })
        .collect();
    let refs: Vec<&DMatrix<f64>> = blocks.iter().collect();
    qr_r(&refs, q)
}

/// `R` of the union of row sets given by their `R`s.
pub(crate) fn combine(parts: &[&DMatrix<f64>]) -> DMatrix<f64> {
    let q = parts[0].ncols();
    qr_r(parts, q)
}

/// A least-squares solution read off `R`, in original units.
#[derive(Debug, Clone)]
pub(crate) struct LsSolution {
    /// `[b0, β_1, …, β_p]`.
    pub coef: Vec<f64>,
    pub rss: f64,
    pub tss: f64,
    /// Diagonal of `(AᵀA)⁻¹` for the unscaled `A = [1, x_1, …, x_p]`.
    pub xtx_inv_diag: Vec<f64>,
}

/// Solves `R_AA·β = rhs` for upper-triangular `R_AA` (`r[(i, j)]`, `i, j < m`).
fn back_substitute(r: &DMatrix<f64>, m: usize, rhs: &[f64]) -> Vec<f64> {
    let mut z = vec![0.0; m];
    for i in (0..m).rev() {
        let mut s = rhs[i];
        for (j, zj) in z.iter().enumerate().skip(i + 1) {
            s -= r[(i, j)] * zj;
        }
        z[i] = s / r[(i, i)];
    }
    z
}

/// Reads the solution off `r` (of `[1, x/d, y]`), after checking that every
/// regressor adds something the intercept and the earlier ones do not.
pub(crate) fn solve_r(
    r: &DMatrix<f64>,
    scale: &[f64],
    names: &[String],
    context: &str,
) -> Result<LsSolution> {
    let p = names.len();
    let m = p + 1; // intercept + regressors
    if r.nrows() < m + 1 {
        return Err(Error::invalid(
            context,
            format!(
                "{} rows for {m} coefficients: need at least {} rows",
                r.nrows(),
                m + 1
            ),
        ));
    }
    let rmax = (0..m).fold(0.0f64, |a, i| a.max(r[(i, i)].abs()));
    for j in 1..m {
        if r[(j, j)].abs() <= RANK_TOL * rmax {
            return Err(rank_error(r, j, names, context));
        }
    }
    let rhs: Vec<f64> = (0..m).map(|i| r[(i, m)]).collect();
    let mut coef = back_substitute(r, m, &rhs);
    let rss = r[(m, m)].powi(2);
    let tss = (1..=m).map(|i| r[(i, m)].powi(2)).sum();
    // Rows of R⁻¹: column c of R⁻¹ solves R·z = e_c.
    let mut inv_diag = vec![0.0; m];
    for c in 0..m {
        let mut e = vec![0.0; m];
        e[c] = 1.0;
        let z = back_substitute(r, m, &e);
        for (i, zi) in z.iter().enumerate() {
            inv_diag[i] += zi * zi;
        }
    }
    for j in 1..m {
        coef[j] /= scale[j - 1];
        inv_diag[j] /= scale[j - 1] * scale[j - 1];
    }
    Ok(LsSolution {
        coef,
        rss,
        tss,
        xtx_inv_diag: inv_diag,
    })
}

/// The error for the first rank-deficient column `j` of `A` (0 = intercept):
/// names the earlier columns it is a combination of.
fn rank_error(r: &DMatrix<f64>, j: usize, names: &[String], context: &str) -> Error {
    let rhs: Vec<f64> = (0..j).map(|i| r[(i, j)]).collect();
    let z = back_substitute(r, j, &rhs);
    let zmax = z.iter().fold(0.0f64, |a, v| a.max(v.abs()));
    let partners: Vec<usize> = (0..j).filter(|&i| z[i].abs() > 1e-6 * zmax).collect();
    let name = &names[j - 1];
    let others: Vec<String> = partners
        .iter()
        .filter(|&&i| i > 0)
        .map(|&i| format!("`{}`", names[i - 1]))
        .collect();
    let message = if others.is_empty() {
        format!("column `{name}` is constant: it duplicates the intercept")
    } else {
        let with_intercept = if partners.contains(&0) {
            " and the intercept"
        } else {
            ""
        };
        format!(
            "column `{name}` is collinear with {}{with_intercept}: drop it or one of them",
            others.join(", ")
        )
    };
    Error::invalid(context, message)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunked_r_equals_one_shot_r_up_to_signs() {
        let n = 10_000;
        let x0: Vec<f64> = (0..n).map(|i| (i as f64 * 0.013).sin()).collect();
        let x1: Vec<f64> = (0..n).map(|i| 1500.0 + (i as f64 * 0.7).cos()).collect();
        let y: Vec<f64> = (0..n).map(|i| 3.0 * x0[i] + 0.1 * x1[i]).collect();
        let cols = vec![x0, x1];
        let d = Design::new("t", &cols, &y, &["a", "b"]).unwrap();
        let scale = column_scales(&d, "t").unwrap();
        let rows: Vec<usize> = (0..n).collect();
        let r = r_of_rows(&d, &scale, &rows);
        let full = DMatrix::from_fn(n, 4, |i, j| match j {
            0 => 1.0,
            1 | 2 => d.cols[j - 1][i] / scale[j - 1],
            _ => y[i],
        })
        .qr()
        .r();
        for i in 0..4 {
            for j in i..4 {
                let (a, b) = (r[(i, j)].abs(), full[(i, j)].abs());
                assert!((a - b).abs() <= 1e-9 * (1.0 + b), "R[{i},{j}]: {a} vs {b}");
            }
        }
        let s = solve_r(&r, &scale, &d.names, "t").unwrap();
        assert!((s.coef[1] - 3.0).abs() < 1e-9 && (s.coef[2] - 0.1).abs() < 1e-9);
    }
}
