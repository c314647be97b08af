//! What the grouped fit adds to the fleet's files: the columns of
//! `fleet.parquet` (`maker`, `fold`, `simulated_start_l_per_100km` /
//! `error_start_pct` at the constants' cited start values,
//! `simulated_oof_l_per_100km` / `error_oof_pct` out of fold,
//! `simulated_fleet_l_per_100km` / `error_fleet_pct` at the all-fleet
//! constants), the `fit` section of `fleet.json` ([`FitSummary`]) and
//! `technologies.toml` ([`technologies_toml`]).

use std::collections::{BTreeMap, HashMap};
use std::sync::Arc;

use arrow::array::{ArrayRef, Float64Array, StringArray, UInt64Array};
use serde::{Deserialize, Serialize};

use super::fit::{Applies, FitOutcome};
use super::output::{distributions_of, Distribution};
use super::{procedure, FleetRow, FleetRun};

/// One fitted constant in `fleet.json` and `technologies.toml`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ConstantResult {
    pub name: String,
    pub key: String,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub applies: Option<Applies>,
    /// Vehicles it applies to (in the fit).
    pub vehicles: usize,
    pub min: f64,
    pub max: f64,
    pub start: f64,
    pub source: String,
    /// The all-fleet fit's value.
    pub value: f64,
    pub per_fold: Vec<f64>,
    pub fold_min: f64,
    pub fold_max: f64,
    /// Standard deviation over the folds (n − 1).
    pub fold_sd: f64,
    /// `min` or `max` where the all-fleet value lies within 0.1 % of the range
    /// of a bound; empty otherwise.
    pub at_bound: String,
}

/// The `fit` section of `fleet.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitSummary {
    pub group_column: String,
    pub folds: usize,
    pub seed: u64,
    pub iterations: usize,
    pub relinearise: usize,
    pub huber_pct: f64,
    /// Objective: Σ w·Huber(ln(sim/measured)) per test of each car.
    pub loss: String,
    pub weights: BTreeMap<String, f64>,
    pub cars: usize,
    pub cars_per_fold: Vec<usize>,
    pub makers_per_fold: Vec<usize>,
    /// Maker → fold (0-based).
    pub fold_of_maker: BTreeMap<String, usize>,
    pub constants: Vec<ConstantResult>,
    /// Mean objective per car at the start and the end: folds, then all-fleet.
    pub objective_start: Vec<f64>,
    pub objective_end: Vec<f64>,
    /// Simulations of one car (every test) the fit ran.
    pub car_simulations: u64,
    pub wall_s: f64,
    /// The distributions per prediction: `start` (the constants' cited
    /// values), `out_of_fold`, `in_fold` (each fold's fit on its own cars,
    /// pooled), `all_fleet` (the all-fleet constants, in sample).
    pub distributions: BTreeMap<String, Vec<Distribution>>,
}

/// Per (vehicle id, test, phase): simulated L/100 km.
type Lookup = HashMap<(String, usize, String), f64>;

fn lookup(m: &BTreeMap<String, Vec<FleetRow>>) -> Lookup {
    let mut out = HashMap::new();
    for (id, rows) in m {
        for r in rows {
            out.insert(
                (id.clone(), r.test, r.phase.clone()),
                r.fuel_sim_l_per_100km,
            );
        }
    }
    out
}

fn error_pct(sim: f64, measured: f64) -> f64 {
    100.0 * (sim / measured - 1.0)
}

/// The simulated fuel of every run row at the start, out of fold and
/// all-fleet (NaN where the car failed there).
pub struct Predictions {
    pub start: Vec<f64>,
    pub oof: Vec<f64>,
    pub fleet: Vec<f64>,
}

pub fn predictions(run: &FleetRun, fit: &FitOutcome) -> Predictions {
    let (s, o, f) = (
        lookup(&fit.start_rows),
        lookup(&fit.oof_rows),
        lookup(&fit.fleet_rows),
    );
    let get = |l: &Lookup, r: &FleetRow| {
        l.get(&(run.vehicles[r.vehicle].id.clone(), r.test, r.phase.clone()))
            .copied()
            .unwrap_or(f64::NAN)
    };
    Predictions {
        start: run.rows.iter().map(|r| get(&s, r)).collect(),
        oof: run.rows.iter().map(|r| get(&o, r)).collect(),
        fleet: run.rows.iter().map(|r| get(&f, r)).collect(),
    }
}

/// The extra columns of `fleet.parquet`: (name, unit, column).
pub fn columns(run: &FleetRun) -> Vec<(String, &'static str, ArrayRef)> {
    let Some(fit) = &run.fit else {
        return Vec::new();
    };
    let p = predictions(run, fit);
    let rows = &run.rows;
    let id = |r: &FleetRow| &run.vehicles[r.vehicle].id;
    let f64s = |v: Vec<f64>| -> ArrayRef { Arc::new(Float64Array::from(v)) };
    let err = |sim: &[f64]| -> Vec<f64> {
        rows.iter()
            .zip(sim)
            .map(|(r, &s)| error_pct(s, r.fuel_measured_l_per_100km))
            .collect()
    };
    vec![
        (
            "maker".into(),
            "-",
            Arc::new(StringArray::from_iter_values(rows.iter().map(|r| {
                fit.folds_of
                    .get(id(r))
                    .map(|x| x.0.clone())
                    .unwrap_or_default()
            }))) as ArrayRef,
        ),
        (
            "fold".into(),
            "-",
            Arc::new(UInt64Array::from(
                rows.iter()
                    .map(|r| fit.folds_of.get(id(r)).map(|x| x.1 as u64))
                    .collect::<Vec<_>>(),
            )) as ArrayRef,
        ),
        (
            "simulated_start_l_per_100km".into(),
            "L/100km",
            f64s(p.start.clone()),
        ),
        ("error_start_pct".into(), "%", f64s(err(&p.start))),
        (
            "simulated_oof_l_per_100km".into(),
            "L/100km",
            f64s(p.oof.clone()),
        ),
        ("error_oof_pct".into(), "%", f64s(err(&p.oof))),
        (
            "simulated_fleet_l_per_100km".into(),
            "L/100km",
            f64s(p.fleet.clone()),
        ),
        ("error_fleet_pct".into(), "%", f64s(err(&p.fleet))),
    ]
}

/// The `fit` section of `fleet.json`.
pub fn summary(run: &FleetRun) -> Option<FitSummary> {
    let fit = run.fit.as_ref()?;
    let spec = run.spec.fit.as_ref()?;
    let p = predictions(run, fit);
    let items = |sim: &[f64]| -> Vec<(usize, usize, &str, f64)> {
        run.rows
            .iter()
            .zip(sim)
            .map(|(r, &s)| {
                (
                    r.vehicle,
                    r.test,
                    r.phase.as_str(),
                    error_pct(s, r.fuel_measured_l_per_100km),
                )
            })
            .collect()
    };
    let mut distributions = BTreeMap::new();
    distributions.insert("start".to_string(), distributions_of(run, &items(&p.start)));
    distributions.insert(
        "out_of_fold".to_string(),
        distributions_of(run, &items(&p.oof)),
    );
    distributions.insert(
        "all_fleet".to_string(),
        distributions_of(run, &items(&p.fleet)),
    );
    // In fold: each fold's fit on its own cars, pooled.
    let index: HashMap<&str, usize> = run
        .vehicles
        .iter()
        .enumerate()
        .map(|(i, v)| (v.id.as_str(), i))
        .collect();
    let measured: HashMap<(usize, usize, &str), f64> = run
        .rows
        .iter()
        .map(|r| {
            (
                (r.vehicle, r.test, r.phase.as_str()),
                r.fuel_measured_l_per_100km,
            )
        })
        .collect();
    let mut in_fold = Vec::new();
    for (id, sets) in &fit.in_fold_rows {
        let Some(&v) = index.get(id.as_str()) else {
            continue;
        };
        for rows in sets {
            for r in rows {
                if let Some(&m) = measured.get(&(v, r.test, r.phase.as_str())) {
                    in_fold.push((
                        v,
                        r.test,
                        r.phase.as_str(),
                        error_pct(r.fuel_sim_l_per_100km, m),
                    ));
                }
            }
        }
    }
    distributions.insert("in_fold".to_string(), distributions_of(run, &in_fold));
    let constants = fit
        .constants
        .iter()
        .enumerate()
        .map(|(j, c)| {
            let fold: Vec<f64> = fit.per_fold.iter().map(|x| x[j]).collect();
            let n = fold.len() as f64;
            let mean = fold.iter().sum::<f64>() / n;
            let sd =
                (fold.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
            let v = fit.all_fleet[j];
            let tol = 1e-3 * (c.max - c.min);
            ConstantResult {
                name: c.name.clone(),
                key: c.key.clone(),
                applies: c.applies.clone(),
                vehicles: fit.active_count[j],
                min: c.min,
                max: c.max,
                start: c.start,
                source: c.source.clone(),
                value: v,
                fold_min: fold.iter().copied().fold(f64::INFINITY, f64::min),
                fold_max: fold.iter().copied().fold(f64::NEG_INFINITY, f64::max),
                fold_sd: sd,
                per_fold: fold,
                at_bound: if v <= c.min + tol {
                    "min".into()
                } else if v >= c.max - tol {
                    "max".into()
                } else {
                    String::new()
                },
            }
        })
        .collect();
    let mut fold_of_maker = BTreeMap::new();
    for (maker, fold) in fit.folds_of.values() {
        fold_of_maker.insert(maker.clone(), *fold);
    }
    Some(FitSummary {
        group_column: spec.group_column.clone(),
        folds: spec.folds,
        seed: spec.seed,
        iterations: spec.iterations,
        relinearise: spec.relinearise,
        huber_pct: spec.huber_pct,
        loss: format!(
            "sum over vehicles and tests of w_test * Huber(ln(simulated/measured), delta = ln(1 + {}/100))",
            spec.huber_pct
        ),
        weights: run
            .spec
            .tests
            .iter()
            .map(|t| (t.name.clone(), spec.weight(&t.name)))
            .collect(),
        cars: fit.cars,
        cars_per_fold: fit.cars_per_fold.clone(),
        makers_per_fold: fit.makers_per_fold.clone(),
        fold_of_maker,
        constants,
        objective_start: fit.objective.iter().map(|o| o.0).collect(),
        objective_end: fit.objective.iter().map(|o| o.1).collect(),
        car_simulations: fit.car_simulations,
        wall_s: fit.wall_s,
        distributions,
    })
}

fn figure(ds: &[Distribution], test: &str) -> String {
    ds.iter()
        .find(|d| d.test == test && d.phase == "total" && d.group == "all")
        .map(|d| {
            format!(
                "n {}, median |error| {:.1} %, within ±5 % {:.0} %, p90 {:.1} %",
                d.n,
                d.median_abs_error_pct,
                100.0 * d.within_tolerance_share,
                d.p90_abs_error_pct
            )
        })
        .unwrap_or_else(|| "-".into())
}

/// `technologies.toml`: the all-fleet constants with their fold spread and
/// provenance (the fleet file, rows, folds, the out-of-fold figures).
pub fn technologies_toml(run: &FleetRun, s: &FitSummary, pipeline: &str, hash: &str) -> String {
    let mut t = format!(
        "# Technology constants learned from the fleet by `ptverify fleet {pipeline}`\n\
         # ([fleet.fit]; docs/fleet.md, \"The grouped fit\"). ptverify {}, fingerprint {hash}.\n\
         # Fleet table {} (SHA-256 {}), {} rows used, {} vehicles in the fit, grouped\n\
         # {}-fold over `{}` (seed {}; vehicles per fold {:?}, makers per fold {:?}).\n\
         # Objective: {}.\n\
         # Out of fold (each vehicle judged on constants fitted without its maker):\n",
        env!("CARGO_PKG_VERSION"),
        run.fleet_path.display(),
        run.fleet_sha256,
        run.rows_used,
        s.cars,
        s.folds,
        s.group_column,
        s.seed,
        s.cars_per_fold,
        s.makers_per_fold,
        s.loss,
    );
    let oof = &s.distributions["out_of_fold"];
    let start = &s.distributions["start"];
    for test in run.spec.tests.iter().map(|x| x.name.as_str()) {
        t.push_str(&format!(
            "#   {test}: {} (start: {})\n",
            figure(oof, test),
            figure(start, test)
        ));
    }
    t.push_str("# value = the all-fleet fit; fold_* = the spread of the folds' fits; at_bound = min/max\n# where the value ends on a bound.\n\n");
    for c in &s.constants {
        t.push_str("[[constant]]\n");
        let mut table = toml::map::Map::new();
        table.insert("name".into(), toml::Value::String(c.name.clone()));
        table.insert("key".into(), toml::Value::String(c.key.clone()));
        if let Some(a) = &c.applies {
            table.insert("applies_key".into(), toml::Value::String(a.key.clone()));
            table.insert(
                "applies_equals".into(),
                toml::Value::Array(
                    a.equals
                        .iter()
                        .map(|e| toml::Value::String(e.clone()))
                        .collect(),
                ),
            );
        }
        table.insert("vehicles".into(), toml::Value::Integer(c.vehicles as i64));
        table.insert("value".into(), toml::Value::Float(c.value));
        table.insert("start".into(), toml::Value::Float(c.start));
        table.insert("min".into(), toml::Value::Float(c.min));
        table.insert("max".into(), toml::Value::Float(c.max));
        table.insert("fold_min".into(), toml::Value::Float(c.fold_min));
        table.insert("fold_max".into(), toml::Value::Float(c.fold_max));
        table.insert("fold_sd".into(), toml::Value::Float(c.fold_sd));
        table.insert(
            "per_fold".into(),
            toml::Value::Array(c.per_fold.iter().map(|x| toml::Value::Float(*x)).collect()),
        );
        table.insert("at_bound".into(), toml::Value::String(c.at_bound.clone()));
        table.insert("source".into(), toml::Value::String(c.source.clone()));
        t.push_str(&toml::to_string(&toml::Value::Table(table)).unwrap_or_default());
        t.push('\n');
    }
    t
}

/// One of the worst cars of the run (`fleet.json` `worst`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Worst {
    pub vehicle_id: String,
    pub file: String,
    /// Group name → value.
    pub groups: BTreeMap<String, String>,
    /// Which error ranks them: `error_oof_pct` with a fit, else `error_pct`.
    pub error: String,
    /// Test → its total's error, %.
    pub errors_pct: BTreeMap<String, f64>,
    /// Test → measured fuel, L/100 km.
    pub measured_l_per_100km: BTreeMap<String, f64>,
    /// The worst |error| over the tests, %.
    pub worst_abs_error_pct: f64,
    /// What the row and the run say of the cause (a rule, module source).
    pub cause: String,
}

/// The `n` cars with the largest |error| on a test's total (out of fold
/// where the run has a fit), each with the cause the rules below find:
/// the simulated car missed the cycle's demand; a measured city (FTP)
/// consumption at or below the highway one (a hybrid's or stop-start's
/// signature, no conventional model gives it); every test off the same way
/// by more than the tolerance (the engine's efficiency or technology for the
/// car); else the test whose error it is (its procedure's load: cold start,
/// high power).
pub fn worst(run: &FleetRun, n: usize) -> Vec<Worst> {
    let pred = run.fit.as_ref().map(|f| predictions(run, f));
    let err_of = |i: usize| -> f64 {
        let r = &run.rows[i];
        match &pred {
            Some(p) => error_pct(p.oof[i], r.fuel_measured_l_per_100km),
            None => r.error_pct,
        }
    };
    let tol = run.spec.tolerance_pct;
    let mut cars: Vec<Worst> = Vec::new();
    for (vi, v) in run.vehicles.iter().enumerate() {
        let mut errors = BTreeMap::new();
        let mut measured = BTreeMap::new();
        let mut demand = 0;
        for (i, r) in run.rows.iter().enumerate() {
            if r.vehicle != vi || r.phase != procedure::TOTAL {
                continue;
            }
            demand += r.steps_demand_not_met;
            let e = err_of(i);
            if e.is_finite() {
                errors.insert(run.spec.tests[r.test].name.clone(), e);
                measured.insert(
                    run.spec.tests[r.test].name.clone(),
                    r.fuel_measured_l_per_100km,
                );
            }
        }
        let Some((worst_test, &worst_e)) =
            errors.iter().max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
        else {
            continue;
        };
        let city = run
            .spec
            .tests
            .iter()
            .find(|t| t.procedure == "epa-ftp75")
            .map(|t| t.name.clone());
        let hwy = run
            .spec
            .tests
            .iter()
            .find(|t| t.procedure == "epa-hwfet")
            .map(|t| t.name.clone());
        let city_at_or_below_hwy = match (
            city.and_then(|c| measured.get(&c).copied()),
            hwy.and_then(|h| measured.get(&h).copied()),
        ) {
            (Some(c), Some(h)) => c <= h,
            _ => false,
        };
        let all_same = errors.len() > 1
            && (errors.values().all(|e| *e > tol) || errors.values().all(|e| *e < -tol));
        let cause = if demand > 0 {
            format!("the simulated car cannot follow the cycle ({demand} steps with the demand not met): the generic full-load curve or the gearbox gives too little power")
        } else if city_at_or_below_hwy {
            "measured FTP consumption at or below the HWFET one: a hybrid's or stop-start's signature that the row does not name; a conventional model cannot give it".into()
        } else if all_same {
            format!(
                "every test {} by more than {tol} %: the engine's efficiency for this car (its technology or rating, e.g. a mild hybrid or cylinder deactivation the row does not name)",
                if worst_e > 0.0 { "over" } else { "under" }
            )
        } else {
            format!("the {worst_test} test alone: its load (cold start and idle on the FTP, high power on the US06, the top gear on the HWFET) is modelled worse for this car")
        };
        cars.push(Worst {
            vehicle_id: v.id.clone(),
            file: v.file.clone(),
            groups: run
                .spec
                .groups
                .iter()
                .zip(&v.groups)
                .map(|(g, x)| (g.name.clone(), x.clone()))
                .collect(),
            error: if pred.is_some() {
                "error_oof_pct".into()
            } else {
                "error_pct".into()
            },
            errors_pct: errors,
            measured_l_per_100km: measured,
            worst_abs_error_pct: worst_e.abs(),
            cause,
        });
    }
    cars.sort_by(|a, b| {
        b.worst_abs_error_pct
            .total_cmp(&a.worst_abs_error_pct)
            .then(a.vehicle_id.cmp(&b.vehicle_id))
    });
    cars.truncate(n);
    cars
}
