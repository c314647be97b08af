//! The fleet stage's library work on the shipped EPA pipeline
//! (`pipelines/epa_fleet.toml`, 1 000+ cars): load and check the fleet
//! table and templates, turn every row into its vehicle file, and simulate
//! every car on every test (FTP-75 in three bags with its cold start and
//! soak, HWFET preconditioned, US06) on 2 threads — without the grouped fit,
//! which is minutes, not a criterion sample: with
//! `PTVERIFY_BENCH_FLEET_FIT=1` it is run and timed once and printed.
//!
//! `cargo test --release --bench fleet -- --bench` (make bench)

use std::path::Path;
use std::time::{Duration, Instant};

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use ptverify::fleet;
use ptverify::pipeline::Pipeline;

const JOBS: usize = 2;

fn run(spec: &fleet::FleetSpec, p: &Pipeline) -> fleet::FleetRun {
    let inputs = fleet::load(spec, &p.path, p.file.strategy.clone()).unwrap();
    let prep = fleet::prepare(&inputs).unwrap();
    fleet::run(
        &inputs,
        prep,
        &fleet::Options {
            vehicles_dir: Path::new("out/bench/epa_fleet/vehicles").to_path_buf(),
            jobs: JOBS,
        },
        &|_, _| {},
        &|_| {},
    )
    .unwrap()
}

fn bench_fleet(c: &mut Criterion) {
    let p = Pipeline::load(Path::new("pipelines/epa_fleet.toml")).unwrap();
    let with_fit = p.file.fleet.clone().unwrap();
    let mut spec = with_fit.clone();
    spec.fit = None;
    let mut g = c.benchmark_group("fleet");
    g.sample_size(10).measurement_time(Duration::from_secs(60));
    g.bench_function("epa_fleet_every_car_every_test_2_threads", |b| {
        b.iter(|| black_box(run(&spec, &p).rows.len()))
    });
    g.finish();
    if std::env::var("PTVERIFY_BENCH_FLEET_FIT").as_deref() == Ok("1") {
        let t = Instant::now();
        let r = run(&with_fit, &p);
        let fit = r.fit.as_ref().unwrap();
        eprintln!(
            "fleet with the grouped fit ({} cars, {} car simulations): {:.1} s on {JOBS} threads (the fit {:.1} s)",
            fit.cars,
            fit.car_simulations,
            t.elapsed().as_secs_f64(),
            fit.wall_s
        );
    }
}

criterion_group!(benches, bench_fleet);
criterion_main!(benches);
