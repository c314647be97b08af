//! The trust-score stages as the library runs them: the fit of
//! each `[fit] model` (mlr, willans, forest, best) with row and run folds on
//! the thesis's 875-run database (Parquet read + 5-fold fit, as `fit` calls
//! it; no bootstrap), the forest with its 20-resample bootstrap, the bootstrap of
//! 200 resamples over its runs, and `validate` over the shipped fleet
//! (`pipelines/fleet_validation.toml`) with its per-cycle databases already
//! swept (fits, bootstraps, simulation and judging of every fleet car).
//!
//! The databases are built once, before any timing, under `out/bench/` (the
//! sweep skips them when up to date); the first `validate` starts cold (its
//! sweeps included) and is timed once and printed. Everything runs on one thread.
//!
//! `cargo bench --bench trust`
//!
//! `bench_statement` times the trust statement on a synthetic
//! evidence table the size of the EPA fleet (3 000 vehicle × test rows, 40
//! makes, 10 numeric features, 3 tests): `trust fit`'s library work (the
//! grouped 5-fold validation over makes with every fold's fit, then the fit
//! on every row) and one prediction. It runs first; the issue-13 groups'
//! databases are built after it.

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use ptverify::pipeline::Pipeline;
use ptverify::rank::{bootstrap_model, fit_surrogate, select_features, Database};
use ptverify::regression::BootstrapOptions;
use ptverify::sweep::database::Layout;
use ptverify::sweep::{sweep_shard, RunOptions, ShardSpec};
use ptverify::validate;

const OUT: &str = "out/bench";

fn one_thread() -> RunOptions {
    RunOptions {
        jobs: 1,
        ..RunOptions::default()
    }
}

fn bench_trust(c: &mut Criterion) {
    // The thesis database (table 5.1, 875 runs of WLTC 3b).
    let thesis = Pipeline::load(Path::new("pipelines/thesis.toml")).unwrap();
    let db_dir = Path::new(OUT).join("thesis").join("database");
    let t = Instant::now();
    let sweep = thesis.sweep().unwrap();
    sweep_shard(
        &sweep,
        &Layout::new(&db_dir),
        ShardSpec::whole(),
        &one_thread(),
        &|_| {},
    )
    .unwrap();
    eprintln!(
        "thesis database ({} runs) ready in {:.1} s",
        sweep.design.n_runs(),
        t.elapsed().as_secs_f64()
    );
    let db = Database::open(&db_dir).unwrap();
    let features = &thesis.file.features;
    let target = features.target.clone();
    // The LASSO selection the `mlr` mode fits on (the select-features stage,
    // row folds as the thesis pipeline), once, untimed by criterion.
    let t = Instant::now();
    let selected = select_features(&db, features).unwrap().cv.selected;
    eprintln!(
        "select-features (row folds): {} in {:.1} s",
        selected.join(", "),
        t.elapsed().as_secs_f64()
    );

    let mut group = c.benchmark_group("trust: fit on the 875-run thesis database");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    for model in ["mlr", "willans", "forest", "best"] {
        for grouped_by_run in [false, true] {
            let mut spec = thesis.file.fit.clone();
            spec.model = model.to_string();
            spec.grouped_by_run = grouped_by_run;
            spec.clamp_at_zero = model == "willans";
            spec.bootstrap_resamples = 0;
            let folds = if grouped_by_run { "run" } else { "row" };
            group.bench_function(format!("{model}, {folds} folds"), |b| {
                b.iter(|| black_box(fit_surrogate(&db, &selected, &target, &spec, false).unwrap()))
            });
        }
    }
    group.finish();

    let mut group = c.benchmark_group("trust: bootstrap over runs on the thesis database");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    let opts = BootstrapOptions::default();
    assert_eq!(opts.resamples, 200);
    group.bench_function("200 resamples, mlr regressors", |b| {
        b.iter(|| black_box(bootstrap_model(&db, &selected, &target, &opts).unwrap()))
    });
    // The forest's bootstrap: [fit.forest] bootstrap_resamples (20) forests
    // of bootstrap_trees (8) trees, with the forest's fit and run folds.
    let mut spec = thesis.file.fit.clone();
    spec.model = "forest".to_string();
    spec.grouped_by_run = true;
    spec.bootstrap_resamples = 200;
    group.bench_function("forest: fit + 20 resample forests, run folds", |b| {
        b.iter(|| black_box(fit_surrogate(&db, &selected, &target, &spec, false).unwrap()))
    });
    group.finish();

    // `validate` over the shipped fleet.
    let fleet = Pipeline::load(Path::new("pipelines/fleet_validation.toml")).unwrap();
    let opts = validate::Options {
        out_dir: Path::new(OUT).join("fleet_validation"),
        jobs: 1,
        force: false,
    };
    // Cold: the per-cycle sweeps run too.
    let _ = std::fs::remove_dir_all(&opts.out_dir);
    let t = Instant::now();
    let v = validate::run(&fleet, &opts, &|_| {}).unwrap();
    eprintln!(
        "validate end to end (cold, sweeps included, 1 thread): {} rows, {} surrogates in {:.1} s",
        v.rows.len(),
        v.surrogates.len(),
        t.elapsed().as_secs_f64()
    );
    let mut group = c.benchmark_group("trust: validate over the shipped fleet");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function("databases swept: fits + simulate + judge", |b| {
        b.iter(|| black_box(validate::run(&fleet, &opts, &|_| {}).unwrap()))
    });
    group.finish();
}

fn synthetic_evidence(makes: usize, vehicles: usize) -> ptverify::trust::Evidence {
    use ptverify::trust::{Evidence, EvidenceRow};
    let mut rng = ptverify::rng::Rng::new(7);
    let features = 10;
    let mut rows = Vec::new();
    for m in 0..makes {
        let make = 2.0 * rng.next_f64() - 1.0;
        for v in 0..vehicles {
            let x: Vec<f64> = (0..features).map(|_| 4.0 * rng.next_f64() - 2.0).collect();
            for (t, offset) in [("ftp75", -6.0), ("hwfet", 2.0), ("us06", 0.0)] {
                let noise = (0.4 * x[1]).exp() * (rng.next_f64() - 0.5) * 4.0;
                rows.push(EvidenceRow {
                    source: 0,
                    vehicle: format!("m{m} v{v}"),
                    group: format!("m{m}"),
                    test: t.to_string(),
                    numeric: x.clone(),
                    categorical: vec![],
                    error_pct: offset + 1.5 * x[0] - 0.5 * x[2] + make + noise,
                    mode_reliable: vec![],
                });
            }
        }
    }
    Evidence {
        numeric_names: (0..features).map(|j| format!("x{j}")).collect(),
        categorical_names: vec![],
        modes: vec![],
        sources: vec!["synthetic".into()],
        error_columns: vec!["error_pct".into()],
        rows,
    }
}

fn bench_statement(c: &mut Criterion) {
    use ptverify::trust::{fit, validation::validate, Settings};
    let ev = synthetic_evidence(40, 25);
    let s = Settings::default();
    let all: Vec<usize> = (0..ev.rows.len()).collect();
    let mut group = c.benchmark_group("trust statement: 3000 evidence rows, 40 makes");
    group.sample_size(10);
    group.measurement_time(Duration::from_secs(10));
    group.bench_function(
        "trust fit (grouped 5-fold validation + fit), 1 thread",
        |b| {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            b.iter(|| {
                pool.install(|| {
                    black_box(validate(&ev, &s).unwrap());
                    black_box(fit(&ev, &all, &s).unwrap())
                })
            })
        },
    );
    let model = fit(&ev, &all, &s).unwrap();
    let row = &ev.rows[17];
    group.bench_function("one prediction", |b| {
        b.iter(|| black_box(model.predict(&row.raw())))
    });
    group.finish();
}

criterion_group!(benches, bench_statement, bench_trust);
criterion_main!(benches);
