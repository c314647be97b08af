//! Sweep designs: which factor combinations a sweep simulates.
//!
//! A pipeline file's `[sweep]` table is read into a [`SweepSpec`] (serde), then
//! checked against the factor names the simulator knows and turned into a
//! [`Design`]; [`Design::generate`] lists its [`Run`]s.
//!
//! ```toml
//! [sweep]
//! design = "full-factorial"     # default; or "latin-hypercube", "sobol", "saltelli"
//! # runs = 200                  # latin-hypercube, sobol, saltelli (base samples) only
//! # seed = 1                    # latin-hypercube only (required there)
//!
//! # Form 1: a table. Factors are ordered by NAME (alphabetically), whatever
//! # their order in the file, so the design never depends on a TOML parser's
//! # map ordering.
//! [sweep.factors]
//! bsfc_scale = "0.9:0.05:1.2"
//! mass_scale = "0.8:0.1:1.2"
//! ice_torque_scale = "0.8:0.1:1.2"
//! em_torque_scale = [0.8, 0.9, 1.0, 1.1, 1.2]
//!
//! # Form 2: an array of tables, in FILE order. Use it to choose the loop
//! # nesting, e.g. the thesis's table 5.1 order (bsfc, mass, ice_torque,
//! # em_torque, the last varying fastest):
//! # [[sweep.factors]]
//! # name = "bsfc_scale"
//! # levels = "0.9:0.05:1.2"
//! # [[sweep.factors]]
//! # name = "mass_scale"
//! # levels = "0.8:0.1:1.2"
//! ```
//!
//! Levels are parsed by [`super::levels::parse_levels`]. The factor order fixes
//! the run order of a full-factorial design, the Sobol' dimension each factor
//! gets, and the [`Design::config_hash`], so it is part of the design.
//!
//! The designs:
//!
//! * **full-factorial**: every combination of levels, like the thesis's nested
//!   for-loops (section 5.3): run 0 takes every factor's first level, and the
//!   LAST factor varies fastest. Table 5.1 gives 7·5·5·5 = 875 runs.
//! * **latin-hypercube**: `runs` points. Each factor's interval [min, max] of
//!   its levels is cut into `runs` equal strata and every stratum holds exactly
//!   one run; within a stratum the value is uniform, and the strata are paired
//!   across factors by independent random permutations drawn from `seed`.
//! * **sobol**: points 1..=`runs` of the Sobol' sequence (Joe–Kuo directions,
//!   see [`super::sobol`]; the all-zero point 0 skipped), scaled to each
//!   factor's [min, max]. Unscrambled, so it takes no seed. Its balance
//!   properties are best when `runs + 1` is a power of two.
//! * **saltelli**: the design of Sobol' sensitivity indices (see
//!   [`saltelli`] and `crate::sensitivity`): `runs` base samples N give
//!   N·(d + 2) runs for d factors. Unscrambled, no seed.
//!
//! For the space-filling designs only the smallest and largest level of a
//! factor matter; a factor with one level is held at it.

use std::collections::BTreeSet;
use std::fmt;

use serde::Deserialize;
use sha2::{Digest, Sha256};

use super::levels::parse_levels;
use super::sobol;
use crate::error::{Error, Result};
use crate::rng::Rng;

/// The most runs a design may have (docs/cli.md, "How big a sweep may
/// be"): every run writes one row per cycle step to the steps table, ~66
/// bytes of Parquet a row ([`BYTES_PER_STEP_ROW`]), so a million runs of a
/// 1 800-step cycle are ~120 GB on disk and ~2 core-hours at the 3.4 µs a
/// step takes ([`SECONDS_PER_STEP`], the Camry on UDDS, thesis strategy; ECMS
/// and DP take 10-100 times more), and the design's points are held in
/// memory while a shard runs (8 bytes per factor per run). Larger is
/// refused; a design above [`LONG_SWEEP_RUNS`] prints its estimate first
/// (`sweep --dry-run` prints it and stops).
pub const MAX_RUNS: u64 = 1_000_000;

/// Parquet bytes per steps-table row (measured: 57.5 MB for the 876 160 rows
/// of pipelines/camry_sensitivity.toml).
pub const BYTES_PER_STEP_ROW: f64 = 66.0;

/// Core-seconds per simulated step (measured: 640 runs of UDDS, 1 369 steps,
/// at 216 runs/s on one thread: 3.4 µs a step, the thesis strategy).
pub const SECONDS_PER_STEP: f64 = 3.4e-6;

/// A design of more runs than this prints its estimate (runs, rows, disk,
/// time) before it starts.
pub const LONG_SWEEP_RUNS: u64 = 10_000;

/// The fewest base points of a Saltelli design: with fewer, the variance
/// the Sobol' indices divide by, and their bootstrap, rest on a handful of
/// values.
pub const MIN_SALTELLI_RUNS: u64 = 8;

/// Which kind of design a sweep uses (TOML: `design = "..."`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum DesignKind {
    #[default]
    FullFactorial,
    LatinHypercube,
    Sobol,
    /// Saltelli's design for Sobol' indices: `runs` base points A and B, then
    /// for each factor i the points A with factor i taken from B.
    Saltelli,
}

impl DesignKind {
    /// The name used in TOML files and in the canonical serialisation.
    pub fn as_str(self) -> &'static str {
        match self {
            DesignKind::FullFactorial => "full-factorial",
            DesignKind::LatinHypercube => "latin-hypercube",
            DesignKind::Sobol => "sobol",
            DesignKind::Saltelli => "saltelli",
        }
    }
}

impl fmt::Display for DesignKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// A pipeline's `[sweep]` table as written; [`Design::new`] checks it.
///
/// `factors` stays a raw TOML value because it takes two shapes (a table or an
/// array of tables, see the module docs) and its errors should name the factor.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    #[serde(default)]
    pub design: DesignKind,
    #[serde(default)]
    pub runs: Option<u64>,
    #[serde(default)]
    pub seed: Option<u64>,
    pub factors: toml::Value,
}

/// One swept factor: its name (a key the simulator knows) and its levels.
#[derive(Debug, Clone, PartialEq)]
pub struct Factor {
    pub name: String,
    pub levels: Vec<f64>,
}

impl Factor {
    /// Smallest level.
    pub fn min(&self) -> f64 {
        self.levels.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Largest level.
    pub fn max(&self) -> f64 {
        self.levels
            .iter()
            .copied()
            .fold(f64::NEG_INFINITY, f64::max)
    }
}

/// One simulation run: its id (0-based, dense, the row order of `runs.parquet`)
/// and the value of every factor, in the design's factor order.
#[derive(Debug, Clone, PartialEq)]
pub struct Run {
    pub run_id: u64,
    pub factors: Vec<(String, f64)>,
}

impl Run {
    /// The value of factor `name`, if the design sweeps it.
    pub fn value(&self, name: &str) -> Option<f64> {
        self.factors
            .iter()
            .find(|(n, _)| n == name)
            .map(|&(_, v)| v)
    }
}

/// A checked sweep design.
#[derive(Debug, Clone, PartialEq)]
pub struct Design {
    kind: DesignKind,
    factors: Vec<Factor>,
    runs: u64,
    seed: Option<u64>,
}

impl Design {
    /// Check a [`SweepSpec`] against the factor names the caller knows.
    ///
    /// Errors name the offending key: an unknown or repeated factor, a bad
    /// level, `runs`/`seed` missing where the design needs them or given where
    /// they would have no effect, too many factors for Sobol', or a
    /// full-factorial design whose run count overflows.
    pub fn new(spec: &SweepSpec, known: &[&str]) -> Result<Design> {
        Design::new_with(spec, &|name| known.contains(&name), &known.join(", "))
    }

    /// [`Design::new`] with the known factor names given by a predicate, for
    /// open-ended name sets such as any dotted key of a vehicle file;
    /// `described` lists them in the error for an unknown factor. The caller
    /// checks that such names exist where they point (e.g. by building a
    /// vehicle with them) before running anything.
    pub fn new_with(
        spec: &SweepSpec,
        is_known: &dyn Fn(&str) -> bool,
        described: &str,
    ) -> Result<Design> {
        let known = Known {
            is_known,
            described,
        };
        let factors = parse_factors(&spec.factors, &known)?;
        let kind = spec.design;
        if kind == DesignKind::Saltelli && 2 * factors.len() > sobol::MAX_DIMS {
            return Err(Error::invalid(
                "sweep.factors",
                format!(
                    "{} factors, but the Saltelli design (2 Sobol' dimensions per factor) supports at most {}",
                    factors.len(),
                    sobol::MAX_DIMS / 2
                ),
            ));
        }
        if kind == DesignKind::Sobol && factors.len() > sobol::MAX_DIMS {
            return Err(Error::invalid(
                "sweep.factors",
                format!(
                    "{} factors, but the Sobol' design supports at most {}",
                    factors.len(),
                    sobol::MAX_DIMS
                ),
            ));
        }
        Ok(Design {
            kind,
            runs: run_count(kind, spec.runs, &factors)?,
            seed: seed_for(kind, spec.seed)?,
            factors,
        })
    }

    pub fn kind(&self) -> DesignKind {
        self.kind
    }

    /// The factors, in design order.
    pub fn factors(&self) -> &[Factor] {
        &self.factors
    }

    /// The factor names, in design order.
    pub fn factor_names(&self) -> Vec<&str> {
        self.factors.iter().map(|f| f.name.as_str()).collect()
    }

    /// The seed, for a latin-hypercube design.
    pub fn seed(&self) -> Option<u64> {
        self.seed
    }

    /// How many runs [`Design::generate`] gives, without generating them.
    pub fn n_runs(&self) -> u64 {
        self.runs
    }

    /// Every run of the design, `run_id` 0..n_runs in order.
    pub fn generate(&self) -> Vec<Run> {
        let unit_or_values: Vec<Vec<f64>> = match self.kind {
            DesignKind::FullFactorial => self.full_factorial(),
            DesignKind::LatinHypercube => {
                let seed = self.seed.expect("checked in Design::new");
                self.scale(latin_hypercube(self.runs, self.factors.len(), seed))
            }
            DesignKind::Sobol => self.scale(sobol::points(self.runs, self.factors.len())),
            DesignKind::Saltelli => {
                let d = self.factors.len();
                let base = self.runs / (d as u64 + 2);
                self.scale(saltelli(base, d))
            }
        };
        unit_or_values
            .into_iter()
            .enumerate()
            .map(|(i, values)| Run {
                run_id: i as u64,
                factors: self
                    .factors
                    .iter()
                    .map(|f| f.name.clone())
                    .zip(values)
                    .collect(),
            })
            .collect()
    }

    /// The canonical text the config hash is taken over: a version line, the
    /// design kind, runs, seed (`none` if not used), and one line per factor in
    /// order with its levels as the hex bit patterns of the `f64`s (exact, and
    /// independent of how Rust prints floats).
    pub fn canonical(&self) -> String {
        let mut text = String::from("ptverify sweep design v1\n");
        text += &format!("design {}\n", self.kind);
        text += &format!("runs {}\n", self.runs);
        match self.seed {
            Some(s) => text += &format!("seed {s}\n"),
            None => text += "seed none\n",
        }
        for f in &self.factors {
            text += &format!("factor {}", f.name);
            for x in &f.levels {
                text += &format!(" {:016x}", x.to_bits());
            }
            text += "\n";
        }
        text
    }

    /// SHA-256 of [`Design::canonical`], as 64 lowercase hex digits. Identical
    /// designs hash identically on every machine; the caller adds vehicle and
    /// cycle hashes for the database's provenance.
    pub fn config_hash(&self) -> String {
        Sha256::digest(self.canonical().as_bytes())
            .iter()
            .map(|b| format!("{b:02x}"))
            .collect()
    }

    /// Every combination of levels, the last factor varying fastest.
    fn full_factorial(&self) -> Vec<Vec<f64>> {
        (0..self.runs)
            .map(|id| {
                let mut rest = id;
                let mut values = vec![0.0; self.factors.len()];
                for (slot, f) in values.iter_mut().zip(&self.factors).rev() {
                    let n = f.levels.len() as u64;
                    *slot = f.levels[(rest % n) as usize];
                    rest /= n;
                }
                values
            })
            .collect()
    }

    /// Map unit-cube points to each factor's [min, max].
    fn scale(&self, unit: Vec<Vec<f64>>) -> Vec<Vec<f64>> {
        let bounds: Vec<(f64, f64)> = self.factors.iter().map(|f| (f.min(), f.max())).collect();
        unit.into_iter()
            .map(|u| {
                u.iter()
                    .zip(&bounds)
                    .map(|(&u, &(lo, hi))| if lo == hi { lo } else { lo + u * (hi - lo) })
                    .collect()
            })
            .collect()
    }
}

/// Saltelli's design in `[0, 1)^dims` for `n` base samples: points 1..=n of
/// the `2·dims`-dimensional Sobol' sequence give A (the first `dims`
/// coordinates) and B (the last); the design is the n rows of A, the n rows
/// of B, then for each factor i = 0..dims the n rows of A with column i from
/// B (`AB_i`): `n·(dims + 2)` points, in that block order.
pub fn saltelli(n: u64, dims: usize) -> Vec<Vec<f64>> {
    let base = sobol::points(n, 2 * dims);
    let a: Vec<Vec<f64>> = base.iter().map(|p| p[..dims].to_vec()).collect();
    let b: Vec<Vec<f64>> = base.iter().map(|p| p[dims..].to_vec()).collect();
    let mut out = Vec::with_capacity(n as usize * (dims + 2));
    out.extend(a.iter().cloned());
    out.extend(b.iter().cloned());
    for i in 0..dims {
        for (ra, rb) in a.iter().zip(&b) {
            let mut r = ra.clone();
            r[i] = rb[i];
            out.push(r);
        }
    }
    out
}

/// A Latin hypercube in `[0, 1)^dims`: `n` points, one per stratum
/// `[k/n, (k+1)/n)` in every dimension.
///
/// The random stream is consumed dimension by dimension: a Fisher–Yates
/// shuffle of the strata 0..n, then one uniform offset per point. Changing this
/// order changes every seeded design, so keep it.
pub fn latin_hypercube(n: u64, dims: usize, seed: u64) -> Vec<Vec<f64>> {
    let mut rng = Rng::new(seed);
    let mut points = vec![vec![0.0; dims]; n as usize];
    let mut strata: Vec<u64> = (0..n).collect();
    for j in 0..dims {
        strata.sort_unstable();
        rng.shuffle(&mut strata);
        for (point, &k) in points.iter_mut().zip(&strata) {
            point[j] = (k as f64 + rng.next_f64()) / n as f64;
        }
    }
    points
}

/// The number of runs: set by the levels for full-factorial, by `runs` for the
/// others; at most [`MAX_RUNS`] (which is also below [`sobol::MAX_POINTS`]).
fn run_count(kind: DesignKind, runs: Option<u64>, factors: &[Factor]) -> Result<u64> {
    if kind == DesignKind::FullFactorial {
        let n = factors
            .iter()
            .try_fold(1u64, |acc, f| acc.checked_mul(f.levels.len() as u64))
            .filter(|&n| n <= MAX_RUNS);
        let n = n.ok_or_else(|| {
            Error::invalid(
                "sweep.factors",
                format!("the full-factorial design has more than {MAX_RUNS} runs"),
            )
        })?;
        if let Some(r) = runs.filter(|&r| r != n) {
            return Err(Error::invalid(
                "sweep.runs",
                format!(
                    "runs = {r}, but a full-factorial design over these levels has \
                     {n} runs; remove `runs` (it is set by the levels)"
                ),
            ));
        }
        return Ok(n);
    }
    match runs {
        None => Err(Error::invalid(
            "sweep.runs",
            format!("a {kind} design needs `runs = <number of runs>`"),
        )),
        Some(0) => Err(Error::invalid("sweep.runs", "runs must be at least 1")),
        Some(r) if kind == DesignKind::Saltelli && r < MIN_SALTELLI_RUNS => Err(Error::invalid(
            "sweep.runs",
            format!(
                "runs = {r} base points; a saltelli design needs at least {MIN_SALTELLI_RUNS} \
                 (the indices divide by the variance over them; 64 or more give useful intervals)"
            ),
        )),
        Some(r) if r.saturating_mul(factors.len() as u64 + 2) > MAX_RUNS => Err(Error::invalid(
            "sweep.runs",
            format!(
                "{r} runs ({} simulations); at most {MAX_RUNS} are allowed (the ceiling tied to \
                 memory and time, docs/cli.md)",
                if kind == DesignKind::Saltelli {
                    r.saturating_mul(factors.len() as u64 + 2)
                } else {
                    r
                }
            ),
        )),
        // Saltelli: `runs` base samples, n·(d + 2) simulations.
        Some(r) if kind == DesignKind::Saltelli => Ok(r * (factors.len() as u64 + 2)),
        Some(r) => Ok(r),
    }
}

/// The seed: required by latin-hypercube, refused by the deterministic designs
/// (where it would suggest a randomness that is not there).
fn seed_for(kind: DesignKind, seed: Option<u64>) -> Result<Option<u64>> {
    match (kind, seed) {
        (DesignKind::LatinHypercube, None) => Err(Error::invalid(
            "sweep.seed",
            "a latin-hypercube design needs `seed = <integer>` (it fixes the design)",
        )),
        (DesignKind::LatinHypercube, seed) => Ok(seed),
        (_, Some(_)) => Err(Error::invalid(
            "sweep.seed",
            format!("a {kind} design is not random; remove `seed`"),
        )),
        (_, None) => Ok(None),
    }
}

/// Read `[sweep.factors]` in either shape (see the module docs).
/// Which factor names are accepted, and how to list them in an error.
struct Known<'a> {
    is_known: &'a dyn Fn(&str) -> bool,
    described: &'a str,
}

fn parse_factors(value: &toml::Value, known: &Known) -> Result<Vec<Factor>> {
    let factors = match value {
        toml::Value::Table(table) => {
            let mut names: Vec<&String> = table.keys().collect();
            names.sort();
            names
                .into_iter()
                .map(|name| {
                    factor(
                        name,
                        &table[name.as_str()],
                        known,
                        &format!("sweep.factors.{name}"),
                    )
                })
                .collect::<Result<Vec<_>>>()?
        }
        toml::Value::Array(items) => {
            let mut seen = BTreeSet::new();
            let mut out = Vec::with_capacity(items.len());
            for (i, item) in items.iter().enumerate() {
                let ctx = format!("sweep.factors[{i}]");
                let entry = item.as_table().ok_or_else(|| {
                    Error::invalid(&ctx, "expected a table { name = \"...\", levels = ... }")
                })?;
                if let Some(key) = entry.keys().find(|k| *k != "name" && *k != "levels") {
                    return Err(Error::invalid(
                        &ctx,
                        format!("unknown key `{key}`; expected `name` and `levels`"),
                    ));
                }
                let name = entry
                    .get("name")
                    .and_then(toml::Value::as_str)
                    .ok_or_else(|| Error::invalid(&ctx, "missing `name = \"<factor>\"`"))?;
                let levels = entry.get("levels").ok_or_else(|| {
                    Error::invalid(&ctx, format!("factor `{name}`: missing `levels`"))
                })?;
                if !seen.insert(name.to_string()) {
                    return Err(Error::invalid(
                        &ctx,
                        format!("factor `{name}` is listed more than once"),
                    ));
                }
                out.push(factor(
                    name,
                    levels,
                    known,
                    &format!("sweep.factors.{name}"),
                )?);
            }
            out
        }
        _ => {
            return Err(Error::invalid(
                "sweep.factors",
                "expected a table of `name = levels` or an array of tables \
                 [[sweep.factors]] with `name` and `levels`",
            ))
        }
    };
    if factors.is_empty() {
        return Err(Error::invalid("sweep.factors", "no factors to sweep"));
    }
    Ok(factors)
}

fn factor(name: &str, levels: &toml::Value, known: &Known, ctx: &str) -> Result<Factor> {
    if !(known.is_known)(name) {
        return Err(Error::invalid(
            "sweep.factors",
            format!(
                "unknown factor `{name}`; known factors: {}",
                known.described
            ),
        ));
    }
    Ok(Factor {
        name: name.to_string(),
        levels: parse_levels(ctx, levels)?,
    })
}

#[cfg(test)]
mod tests;
