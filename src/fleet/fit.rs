//! Technology constants learned from the fleet, judged on makes left out
//! (`[fleet.fit]`).
//!
//! Some constants no spec row carries (per engine technology the fuel
//! model's efficiency and friction scales, per gearbox kind its losses and
//! shift speeds, the warm-up friction) are the same across many cars. Each
//! is a dotted vehicle key with physical bounds and a cited start value,
//! set on the vehicles its `applies` condition selects (a key of the built
//! vehicle file, e.g. `engine.technology = si_turbo`) the way `calibrate`
//! sets its [`crate::calibrate::Parameter`]s: as a factor on the vehicle
//! file ([`crate::vehicle::Factor`]).
//!
//! # Objective
//!
//! One sum over vehicles and tests: `Σ_car Σ_test w_test · ρ(ln(sim/measured))`
//! on each test's own figure (for the FTP the EPA-weighted one), `ρ` the
//! Huber loss of half-width `δ = ln(1 + huber_pct/100)` (quadratic inside,
//! linear outside: a car the model cannot describe pulls no harder than a
//! car `δ` off).
//!
//! # Search
//!
//! Levenberg–Marquardt with iteratively reweighted (Huber) least squares in
//! the constants normalised to their bounds (`u = (x − min)/(max − min)`,
//! every step projected onto the box). A car depends only on the constants
//! that apply to it (typically 4–5 of 12), so its rows of the Jacobian are
//! forward differences of `difference_step` in `u` over those constants only
//! (one simulation each, in parallel over cars × constants). The Jacobian of
//! the start point is computed once and shared by every fit (the folds' and
//! the all-fleet one); between relinearisations each car's rows follow
//! Broyden's rank-one update from the steps tried (no simulation). A fit is
//! `iterations` trial steps (each one evaluation of its cars: an accepted
//! step lowers the objective and shrinks the damping, a rejected one grows
//! it) with `relinearise` recomputed Jacobians spread over them.
//!
//! # Folds
//!
//! Grouped k-fold over `group_column` (the maker): the makers in order of
//! their vehicle count (largest first, ties in an order drawn from `seed`),
//! each to the fold with the fewest vehicles so far (the lowest index on a
//! tie). Each fold's constants are fitted on the other folds' cars only; a
//! car's out-of-fold prediction uses its own fold's constants, so no
//! constant sees the makes it is judged on. The all-fleet fit (every car)
//! gives the constants shipped as the generic models' defaults.
//!
//! Deterministic: cars are evaluated in parallel but every sum runs in car
//! order, so a fit gives the same constants on any number of threads.

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicU64, Ordering};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use crate::rng::Rng;
use crate::vehicle::{get_key, Factor};

use super::{procedure, FleetRow, Inputs, Options, Prepared};

/// `[fleet.fit]`.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct FitSpec {
    /// Number of folds (default 5).
    #[serde(default = "default_folds")]
    pub folds: usize,
    /// Orders makers of equal size before they are dealt to folds (default 1).
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// The column whose value is a car's group (default `Vehicle Manufacturer Name`).
    #[serde(default = "default_group")]
    pub group_column: String,
    /// Trial steps per fit (default 8).
    #[serde(default = "default_iterations")]
    pub iterations: usize,
    /// Jacobians recomputed during a fit, besides the shared start one (default 1).
    #[serde(default = "default_relinearise")]
    pub relinearise: usize,
    /// Half-width of the Huber loss, % of fuel (default 3).
    #[serde(default = "default_huber")]
    pub huber_pct: f64,
    /// Forward-difference step, fraction of each constant's range (default 0.05).
    #[serde(default = "default_step")]
    pub difference_step: f64,
    /// Weight of each test's figure in the objective (default 1 for every test).
    #[serde(default)]
    pub weights: BTreeMap<String, f64>,
    pub constants: Vec<ConstantSpec>,
}

fn default_folds() -> usize {
    5
}
fn default_seed() -> u64 {
    1
}
fn default_group() -> String {
    "Vehicle Manufacturer Name".into()
}
fn default_iterations() -> usize {
    8
}
fn default_relinearise() -> usize {
    1
}
fn default_huber() -> f64 {
    3.0
}
fn default_step() -> f64 {
    0.05
}

/// One shared constant.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConstantSpec {
    /// Its name in the outputs (letters, digits, `_`, `-`).
    pub name: String,
    /// A dotted key of the vehicle file (a list: every element is set).
    pub key: String,
    pub min: f64,
    pub max: f64,
    /// The start value: the cited default.
    pub start: f64,
    /// Where the start value comes from.
    pub source: String,
    /// The vehicles it is set on (default: every vehicle).
    #[serde(default)]
    pub applies: Option<Applies>,
}

/// A condition on a key of the built vehicle file.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Applies {
    pub key: String,
    pub equals: Vec<String>,
}

/// At most this many constants.
pub const MAX_CONSTANTS: usize = 12;

impl FitSpec {
    /// Checks the table against the fleet's tests; `ctx` is "FILE: [fleet.fit]".
    pub fn check(&self, ctx: &str, tests: &[String]) -> Result<()> {
        let at = |key: String, m: String| Error::invalid(format!("{ctx} {key}"), m);
        if self.folds < 2 {
            return Err(at(
                "folds".into(),
                format!(
                    "{}: at least 2 folds (one left out, the rest fitted)",
                    self.folds
                ),
            ));
        }
        if self.iterations == 0 {
            return Err(at("iterations".into(), "must be at least 1".into()));
        }
        if self.group_column.trim().is_empty() {
            return Err(at(
                "group_column".into(),
                "empty: name the column whose values are the folds' groups".into(),
            ));
        }
        if !(self.huber_pct > 0.0 && self.huber_pct.is_finite()) {
            return Err(at(
                "huber_pct".into(),
                format!("expected a positive number of %, found {}", self.huber_pct),
            ));
        }
        if !(self.difference_step > 0.0 && self.difference_step <= 0.5) {
            return Err(at(
                "difference_step".into(),
                format!("must lie in (0, 0.5], found {}", self.difference_step),
            ));
        }
        for (t, w) in &self.weights {
            if !tests.contains(t) {
                return Err(at(
                    format!("weights.{t}"),
                    format!(
                        "no [[fleet.tests]] is named `{t}` (there are {})",
                        tests.join(", ")
                    ),
                ));
            }
            if !(*w >= 0.0 && w.is_finite()) {
                return Err(at(
                    format!("weights.{t}"),
                    format!("a weight must be a finite number >= 0, found {w}"),
                ));
            }
        }
        if tests.iter().all(|t| self.weight(t) == 0.0) {
            return Err(at("weights".into(), "every test has weight 0".into()));
        }
        if self.constants.is_empty() {
            return Err(at(
                "constants".into(),
                "empty: list at least one [[fleet.fit.constants]] with name, key, min, max, start and source".into(),
            ));
        }
        if self.constants.len() > MAX_CONSTANTS {
            return Err(at(
                "constants".into(),
                format!(
                    "{} constants; at most {MAX_CONSTANTS} can be fitted",
                    self.constants.len()
                ),
            ));
        }
        for (i, c) in self.constants.iter().enumerate() {
            let key = format!("constants[{}] (`{}`)", i + 1, c.name);
            let bad = |m: String| at(key.clone(), m);
            if c.name.is_empty()
                || !c
                    .name
                    .chars()
                    .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
            {
                return Err(bad("a name uses letters, digits, - and _".into()));
            }
            if self.constants[..i].iter().any(|o| o.name == c.name) {
                return Err(bad("two constants have this name".into()));
            }
            if !c.key.contains('.') {
                return Err(bad(format!(
                    "key `{}` is not a dotted key of the vehicle file (e.g. engine.efficiency_scale)",
                    c.key
                )));
            }
            if !(c.min.is_finite() && c.max.is_finite() && c.min < c.max) {
                return Err(bad(format!(
                    "bounds: min = {} must be a number below max = {}",
                    c.min, c.max
                )));
            }
            if !(c.start >= c.min && c.start <= c.max) {
                return Err(bad(format!(
                    "start = {} lies outside [{}, {}]",
                    c.start, c.min, c.max
                )));
            }
            if c.source.trim().is_empty() {
                return Err(bad("`source`: say where the start value comes from".into()));
            }
            if let Some(a) = &c.applies {
                if a.equals.is_empty() {
                    return Err(bad(
                        "applies.equals is empty: it would apply to no vehicle".into()
                    ));
                }
            }
        }
        Ok(())
    }

    /// The weight of a test in the objective.
    pub fn weight(&self, test: &str) -> f64 {
        self.weights.get(test).copied().unwrap_or(1.0)
    }
}

/// Deals the groups to `folds` folds (module documentation): `sizes` is the
/// number of vehicles per group; returns the fold of each group.
pub fn assign_folds(sizes: &[(String, usize)], folds: usize, seed: u64) -> BTreeMap<String, usize> {
    let mut rng = Rng::new(seed);
    let mut order: Vec<(&str, usize, f64)> =
        sizes.iter().map(|(g, n)| (g.as_str(), *n, 0.0)).collect();
    order.sort_by(|a, b| a.0.cmp(b.0));
    for o in &mut order {
        o.2 = rng.next_f64();
    }
    order.sort_by(|a, b| b.1.cmp(&a.1).then(a.2.total_cmp(&b.2)));
    let mut load = vec![0usize; folds];
    let mut out = BTreeMap::new();
    for (g, n, _) in order {
        let f = (0..folds).min_by_key(|&f| (load[f], f)).expect("folds > 0");
        load[f] += n;
        out.insert(g.to_string(), f);
    }
    out
}

/// A car in the fit.
#[derive(Debug, Clone)]
struct Car {
    /// Index into the preparation's vehicles.
    prep: usize,
    fold: usize,
    /// The constants that apply to it.
    active: Vec<usize>,
    /// The tests in its residual vector (those with a measured total and a
    /// weight > 0), in spec order.
    tests: Vec<usize>,
}

/// One car's state at a point: residuals (ln sim/measured per test of
/// [`Car::tests`]; NaN where the simulation failed) and all its rows.
#[derive(Debug, Clone)]
struct State {
    r: Vec<f64>,
    rows: Vec<FleetRow>,
}

/// What the grouped fit found.
#[derive(Debug, Clone)]
pub struct FitOutcome {
    pub constants: Vec<ConstantSpec>,
    /// Vehicle id → (maker, fold).
    pub folds_of: BTreeMap<String, (String, usize)>,
    /// Physical values: the start, every fold's, the all-fleet fit's.
    pub start: Vec<f64>,
    pub per_fold: Vec<Vec<f64>>,
    pub all_fleet: Vec<f64>,
    /// Per fit (folds then all-fleet): objective at the start and the end.
    pub objective: Vec<(f64, f64)>,
    /// Vehicles each constant applies to.
    pub active_count: Vec<usize>,
    /// Cars in the fit and per fold.
    pub cars: usize,
    pub cars_per_fold: Vec<usize>,
    pub makers_per_fold: Vec<usize>,
    /// Simulations of one car run by the fit.
    pub car_simulations: u64,
    pub wall_s: f64,
    /// Per vehicle id: rows at the start point, out of fold, in fold (its
    /// rows at each fold's end it was fitted in), all-fleet.
    pub start_rows: BTreeMap<String, Vec<FleetRow>>,
    pub oof_rows: BTreeMap<String, Vec<FleetRow>>,
    pub in_fold_rows: BTreeMap<String, Vec<Vec<FleetRow>>>,
    pub fleet_rows: BTreeMap<String, Vec<FleetRow>>,
}

struct Ctx<'a> {
    inputs: &'a Inputs,
    vehicles: &'a [Prepared],
    opts: &'a Options,
    spec: &'a FitSpec,
    cars: Vec<Car>,
    pool: rayon::ThreadPool,
    sims: AtomicU64,
    delta: f64,
    weights: Vec<f64>,
}

impl Ctx<'_> {
    fn physical(&self, u: &[f64]) -> Vec<f64> {
        self.spec
            .constants
            .iter()
            .zip(u)
            .map(|(c, &ui)| c.min + (c.max - c.min) * ui.clamp(0.0, 1.0))
            .collect()
    }

    /// One car at normalised point `u`.
    fn eval(&self, car: &Car, u: &[f64]) -> Result<State> {
        let x = self.physical(u);
        let factors: Vec<Factor> = car
            .active
            .iter()
            .map(|&j| Factor::new(&self.spec.constants[j].key, x[j]))
            .collect();
        self.sims.fetch_add(1, Ordering::Relaxed);
        let p = &self.vehicles[car.prep];
        match super::run_with(self.inputs, p, self.opts, &factors)? {
            Ok((_, rows)) => {
                let r = car
                    .tests
                    .iter()
                    .map(|&t| {
                        rows.iter()
                            .find(|r| r.test == t && r.phase == procedure::TOTAL)
                            .map(|r| (r.fuel_sim_l_per_100km / r.fuel_measured_l_per_100km).ln())
                            .unwrap_or(f64::NAN)
                    })
                    .collect();
                Ok(State { r, rows })
            }
            Err(_) => Ok(State {
                r: vec![f64::NAN; car.tests.len()],
                rows: Vec::new(),
            }),
        }
    }

    /// Cars `which` at their points `u_of(car)` (in parallel, in order).
    fn eval_many(
        &self,
        which: &[usize],
        u_of: &(dyn Fn(usize) -> Vec<f64> + Sync),
    ) -> Result<Vec<State>> {
        self.pool.install(|| {
            which
                .par_iter()
                .map(|&c| self.eval(&self.cars[c], &u_of(c)))
                .collect()
        })
    }

    /// The forward-difference Jacobian rows (residual × active constant) of
    /// cars `which` at `u`, given their states there.
    fn jacobian(&self, which: &[usize], u: &[f64], at: &[State]) -> Result<Vec<Vec<Vec<f64>>>> {
        let h = self.spec.difference_step;
        let pairs: Vec<(usize, usize, usize)> = which
            .iter()
            .enumerate()
            .flat_map(|(k, &c)| self.cars[c].active.iter().map(move |&j| (k, c, j)))
            .collect();
        let cols: Vec<(f64, State)> = self.pool.install(|| {
            pairs
                .par_iter()
                .map(|&(_, c, j)| {
                    let mut v = u.to_vec();
                    let step = if u[j] + h <= 1.0 { h } else { -h };
                    v[j] += step;
                    self.eval(&self.cars[c], &v).map(|s| (step, s))
                })
                .collect::<Result<Vec<_>>>()
        })?;
        let mut out: Vec<Vec<Vec<f64>>> = which
            .iter()
            .map(|&c| vec![vec![0.0; self.cars[c].active.len()]; self.cars[c].tests.len()])
            .collect();
        for (&(k, c, j), (step, s)) in pairs.iter().zip(cols) {
            let a = self.cars[c]
                .active
                .iter()
                .position(|&x| x == j)
                .expect("active");
            for (i, row) in out[k].iter_mut().enumerate() {
                let d = (s.r[i] - at[k].r[i]) / step;
                row[a] = if d.is_finite() { d } else { 0.0 };
            }
        }
        Ok(out)
    }

    fn rho(&self, r: f64) -> f64 {
        if !r.is_finite() {
            // A failed simulation: as a car 4 δ off.
            return self.rho(4.0 * self.delta);
        }
        let a = r.abs();
        if a <= self.delta {
            0.5 * r * r
        } else {
            self.delta * (a - 0.5 * self.delta)
        }
    }

    fn cost(&self, which: &[usize], states: &[State]) -> f64 {
        which
            .iter()
            .zip(states)
            .map(|(&c, s)| {
                self.cars[c]
                    .tests
                    .iter()
                    .zip(&s.r)
                    .map(|(&t, &r)| self.weights[t] * self.rho(r))
                    .sum::<f64>()
            })
            .sum()
    }

    /// The damped IRLS step from `u`.
    fn step(
        &self,
        which: &[usize],
        states: &[State],
        jac: &[Vec<Vec<f64>>],
        u: &[f64],
        lambda: f64,
    ) -> Vec<f64> {
        let p = u.len();
        let mut a = vec![vec![0.0; p]; p];
        let mut g = vec![0.0; p];
        for ((&c, s), jc) in which.iter().zip(states).zip(jac) {
            let car = &self.cars[c];
            for (i, &t) in car.tests.iter().enumerate() {
                let r = s.r[i];
                if !r.is_finite() {
                    continue;
                }
                let w = self.weights[t]
                    * if r.abs() <= self.delta {
                        1.0
                    } else {
                        self.delta / r.abs()
                    };
                for (ai, &ji) in car.active.iter().enumerate() {
                    g[ji] += w * jc[i][ai] * r;
                    for (bi, &jb) in car.active.iter().enumerate() {
                        a[ji][jb] += w * jc[i][ai] * jc[i][bi];
                    }
                }
            }
        }
        for j in 0..p {
            a[j][j] += lambda * a[j][j] + 1e-9;
        }
        let rhs: Vec<f64> = g.iter().map(|x| -x).collect();
        let d = solve(a, rhs);
        u.iter()
            .zip(&d)
            .map(|(&ui, &di)| (ui + di).clamp(0.0, 1.0))
            .collect()
    }

    /// Fits on cars `which` from `u0` with their states and Jacobian there.
    fn fit(
        &self,
        label: &str,
        which: &[usize],
        u0: &[f64],
        mut states: Vec<State>,
        mut jac: Vec<Vec<Vec<f64>>>,
        note: &dyn Fn(&str),
    ) -> Result<(Vec<f64>, Vec<State>, f64, f64)> {
        let mut u = u0.to_vec();
        let start_cost = self.cost(which, &states);
        let mut cost = start_cost;
        let mut lambda = 1e-2;
        let n = self.spec.iterations;
        let relin: Vec<usize> = (1..=self.spec.relinearise)
            .map(|k| k * n / (self.spec.relinearise + 1))
            .collect();
        for it in 0..n {
            let trial = self.step(which, &states, &jac, &u, lambda);
            let du: Vec<f64> = trial.iter().zip(&u).map(|(a, b)| a - b).collect();
            if du.iter().all(|d| d.abs() < 1e-7) {
                note(&format!("{label}: converged after {it} steps"));
                break;
            }
            let tried = self.eval_many(which, &|_| trial.clone())?;
            // Broyden's update of each car's rows on its own constants.
            for ((&c, jc), (s_new, s_old)) in which
                .iter()
                .zip(jac.iter_mut())
                .zip(tried.iter().zip(&states))
            {
                let car = &self.cars[c];
                let dx: Vec<f64> = car.active.iter().map(|&j| du[j]).collect();
                let nn: f64 = dx.iter().map(|d| d * d).sum();
                if nn < 1e-14 {
                    continue;
                }
                for (i, row) in jc.iter_mut().enumerate() {
                    let dr = s_new.r[i] - s_old.r[i];
                    if !dr.is_finite() {
                        continue;
                    }
                    let pred: f64 = row.iter().zip(&dx).map(|(a, b)| a * b).sum();
                    let k = (dr - pred) / nn;
                    for (a, d) in row.iter_mut().zip(&dx) {
                        *a += k * d;
                    }
                }
            }
            let c_new = self.cost(which, &tried);
            if c_new < cost {
                u = trial;
                states = tried;
                cost = c_new;
                lambda = (lambda / 3.0).max(1e-6);
            } else {
                lambda *= 4.0;
            }
            note(&format!(
                "{label}: step {}/{n}, objective {:.5} (start {:.5}), damping {lambda:.1e}",
                it + 1,
                cost / which.len() as f64,
                start_cost / which.len() as f64
            ));
            if relin.contains(&(it + 1)) && it + 1 < n {
                jac = self.jacobian(which, &u, &states)?;
            }
        }
        Ok((u, states, start_cost, cost))
    }
}

/// Gaussian elimination with partial pivoting (p ≤ 12); a singular pivot
/// leaves that unknown at 0.
fn solve(mut a: Vec<Vec<f64>>, mut b: Vec<f64>) -> Vec<f64> {
    let n = b.len();
    for k in 0..n {
        let piv = (k..n)
            .max_by(|&i, &j| a[i][k].abs().total_cmp(&a[j][k].abs()))
            .expect("n > 0");
        a.swap(k, piv);
        b.swap(k, piv);
        if a[k][k].abs() < 1e-300 {
            continue;
        }
        for i in k + 1..n {
            let f = a[i][k] / a[k][k];
            for j in k..n {
                a[i][j] -= f * a[k][j];
            }
            b[i] -= f * b[k];
        }
    }
    let mut x = vec![0.0; n];
    for k in (0..n).rev() {
        if a[k][k].abs() < 1e-300 {
            continue;
        }
        let s: f64 = (k + 1..n).map(|j| a[k][j] * x[j]).sum();
        x[k] = (b[k] - s) / a[k][k];
    }
    x
}

/// Whether constant `c` applies to the vehicle file `doc`.
fn applies(c: &ConstantSpec, doc: &toml::Value) -> bool {
    match &c.applies {
        None => true,
        Some(a) => get_key(doc, &a.key)
            .map(|v| a.equals.iter().any(|e| *e == v.text()))
            .unwrap_or(false),
    }
}

/// Runs the grouped fit over the vehicles that simulated (`simulated`: their
/// indices into `vehicles`); `note` gets a line per step.
pub fn run(
    inputs: &Inputs,
    vehicles: &[Prepared],
    simulated: &[usize],
    opts: &Options,
    spec: &FitSpec,
    note: &dyn Fn(&str),
) -> Result<FitOutcome> {
    let t0 = std::time::Instant::now();
    let table = &inputs.table;
    let weights: Vec<f64> = inputs
        .spec
        .tests
        .iter()
        .map(|t| spec.weight(&t.name))
        .collect();
    // Makers and folds.
    let makers: Vec<String> = simulated
        .iter()
        .map(|&i| {
            table
                .cell(&spec.group_column, vehicles[i].rows[0])
                .trim()
                .to_string()
        })
        .collect();
    let mut sizes: BTreeMap<String, usize> = BTreeMap::new();
    for m in &makers {
        *sizes.entry(m.clone()).or_default() += 1;
    }
    let sizes: Vec<(String, usize)> = sizes.into_iter().collect();
    if sizes.len() < spec.folds {
        return Err(Error::invalid(
            format!("{}: [fleet.fit] folds", inputs.pipeline.display()),
            format!(
                "{} folds but only {} values of `{}` among the simulated vehicles",
                spec.folds,
                sizes.len(),
                spec.group_column
            ),
        ));
    }
    let fold_of = assign_folds(&sizes, spec.folds, spec.seed);
    let mut cars = Vec::new();
    for (k, &i) in simulated.iter().enumerate() {
        let p = &vehicles[i];
        let doc: toml::Value = toml::from_str(&p.text)
            .map_err(|e| Error::invalid(format!("fleet vehicle {}", p.file_name), e.to_string()))?;
        let active = spec
            .constants
            .iter()
            .enumerate()
            .filter(|(_, c)| applies(c, &doc))
            .map(|(j, _)| j)
            .collect();
        cars.push(Car {
            prep: i,
            fold: fold_of[&makers[k]],
            active,
            tests: Vec::new(),
        });
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(opts.jobs.max(1))
        .build()
        .map_err(|e| Error::invalid("fleet fit", format!("cannot start the threads: {e}")))?;
    let mut ctx = Ctx {
        inputs,
        vehicles,
        opts,
        spec,
        cars,
        pool,
        sims: AtomicU64::new(0),
        delta: (1.0 + spec.huber_pct / 100.0).ln(),
        weights: weights.clone(),
    };
    let u0: Vec<f64> = spec
        .constants
        .iter()
        .map(|c| (c.start - c.min) / (c.max - c.min))
        .collect();
    let all: Vec<usize> = (0..ctx.cars.len()).collect();
    note(&format!(
        "fit: {} constants over {} vehicles of {} makers in {} folds; the start point",
        spec.constants.len(),
        all.len(),
        fold_of.len(),
        spec.folds
    ));
    let start_states = ctx.eval_many(&all, &|_| u0.clone())?;
    // Each car's residuals: its tests with a measured total and a weight.
    for (car, s) in ctx.cars.iter_mut().zip(&start_states) {
        let mut tests: Vec<usize> = s
            .rows
            .iter()
            .filter(|r| {
                r.phase == procedure::TOTAL
                    && r.fuel_measured_l_per_100km.is_finite()
                    && weights[r.test] > 0.0
            })
            .map(|r| r.test)
            .collect();
        tests.dedup();
        car.tests = tests;
    }
    let start_states: Vec<State> = ctx
        .cars
        .iter()
        .zip(start_states)
        .map(|(car, s)| State {
            r: car
                .tests
                .iter()
                .map(|&t| {
                    s.rows
                        .iter()
                        .find(|r| r.test == t && r.phase == procedure::TOTAL)
                        .map(|r| (r.fuel_sim_l_per_100km / r.fuel_measured_l_per_100km).ln())
                        .unwrap_or(f64::NAN)
                })
                .collect(),
            rows: s.rows,
        })
        .collect();
    note("fit: the start point's Jacobian (shared by every fold)");
    let jac0 = ctx.jacobian(&all, &u0, &start_states)?;
    let mut per_fold = Vec::new();
    let mut objective = Vec::new();
    let mut in_fold_rows: BTreeMap<String, Vec<Vec<FleetRow>>> = BTreeMap::new();
    let mut oof_rows: BTreeMap<String, Vec<FleetRow>> = BTreeMap::new();
    let mut cars_per_fold = Vec::new();
    let mut makers_per_fold = Vec::new();
    let id = |c: usize, ctx: &Ctx| ctx.vehicles[ctx.cars[c].prep].id.clone();
    for f in 0..spec.folds {
        let train: Vec<usize> = all
            .iter()
            .copied()
            .filter(|&c| ctx.cars[c].fold != f)
            .collect();
        let held: Vec<usize> = all
            .iter()
            .copied()
            .filter(|&c| ctx.cars[c].fold == f)
            .collect();
        cars_per_fold.push(held.len());
        makers_per_fold.push(fold_of.values().filter(|&&x| x == f).count());
        let states: Vec<State> = train.iter().map(|&c| start_states[c].clone()).collect();
        let jac: Vec<Vec<Vec<f64>>> = train.iter().map(|&c| jac0[c].clone()).collect();
        let label = format!("fold {}/{}", f + 1, spec.folds);
        let (u, states, c0, c1) = ctx.fit(&label, &train, &u0, states, jac, note)?;
        for (&c, s) in train.iter().zip(states) {
            in_fold_rows.entry(id(c, &ctx)).or_default().push(s.rows);
        }
        let held_states = ctx.eval_many(&held, &|_| u.clone())?;
        for (&c, s) in held.iter().zip(held_states) {
            oof_rows.insert(id(c, &ctx), s.rows);
        }
        objective.push((c0 / train.len() as f64, c1 / train.len() as f64));
        per_fold.push(ctx.physical(&u));
    }
    let (u_all, states_all, c0, c1) =
        ctx.fit("all-fleet", &all, &u0, start_states.clone(), jac0, note)?;
    objective.push((c0 / all.len() as f64, c1 / all.len() as f64));
    let mut folds_of = BTreeMap::new();
    let mut start_rows = BTreeMap::new();
    let mut fleet_rows = BTreeMap::new();
    for (c, (s0, s1)) in start_states.into_iter().zip(states_all).enumerate() {
        let vid = id(c, &ctx);
        folds_of.insert(vid.clone(), (makers[c].clone(), ctx.cars[c].fold));
        start_rows.insert(vid.clone(), s0.rows);
        fleet_rows.insert(vid, s1.rows);
    }
    let active_count = (0..spec.constants.len())
        .map(|j| ctx.cars.iter().filter(|c| c.active.contains(&j)).count())
        .collect();
    Ok(FitOutcome {
        active_count,
        constants: spec.constants.clone(),
        folds_of,
        start: ctx.physical(&u0),
        per_fold,
        all_fleet: ctx.physical(&u_all),
        objective,
        cars: all.len(),
        cars_per_fold,
        makers_per_fold,
        car_simulations: ctx.sims.load(Ordering::Relaxed),
        wall_s: t0.elapsed().as_secs_f64(),
        start_rows,
        oof_rows,
        in_fold_rows,
        fleet_rows,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folds_are_balanced_and_deterministic() {
        let sizes: Vec<(String, usize)> = [("a", 10), ("b", 7), ("c", 7), ("d", 3), ("e", 1)]
            .iter()
            .map(|(g, n)| (g.to_string(), *n))
            .collect();
        let f = assign_folds(&sizes, 2, 1);
        assert_eq!(f, assign_folds(&sizes, 2, 1));
        let load = |k: usize| -> usize {
            sizes
                .iter()
                .filter(|(g, _)| f[g] == k)
                .map(|(_, n)| n)
                .sum()
        };
        // 10 → 0; 7 → 1; 7 → 1 (7 < 10); 3 → 0 (10 < 14); 1 → 0 (13 < 14).
        assert_eq!((load(0), load(1)), (14, 14));
        assert_eq!(f["a"], 0);
    }

    #[test]
    fn the_solver_solves() {
        let a = vec![vec![4.0, 1.0], vec![1.0, 3.0]];
        let x = solve(a, vec![1.0, 2.0]);
        assert!((x[0] - 1.0 / 11.0).abs() < 1e-12 && (x[1] - 7.0 / 11.0).abs() < 1e-12);
    }
}
