//! The surrogate kinds of `[fit] model` as a user runs `fit` and `rank`:
//! the random forest on a nonlinear synthetic database (it beats the MLR on
//! held-out runs and `"best"` chooses it), model.json's round trip through
//! `rank`'s reader, determinism, never-negative estimates and bootstrap
//! intervals of a ranked candidate, and the error of a malformed key.

use std::fs;
use std::path::{Path, PathBuf};

use crate::support::ranking::*;
use ptverify::pipeline::Pipeline;
use ptverify::rank::{estimate, fit_surrogate, CandidateData, Database, Fitted, Model};
use ptverify::rng::Rng;

/// 30 runs of 300 steps: fuel rate a nonlinear function of engine speed
/// and torque (a Willans line whose slope waves with torque, plus a cubic
/// friction term), so neither MLR on the torque nor the Willans line fits.
fn nonlinear_database(dir: &Path) -> PathBuf {
    let mut r = Rng::new(11);
    let n = 30 * 300;
    let run_ids: Vec<u64> = (0..n as u64).map(|i| i / 300).collect();
    let (mut speed, mut torque, mut power, mut fuel) = (vec![], vec![], vec![], vec![]);
    for _ in 0..n {
        let s = 1000.0 + 3000.0 * r.next_f64();
        let t = 200.0 * r.next_f64();
        let p = s * t * std::f64::consts::PI / 30.0 / 1000.0;
        speed.push(s);
        torque.push(t);
        power.push(p);
        fuel.push(
            0.1 + 0.02 * p * (1.0 + 0.6 * (t / 25.0).sin())
                + (s / 2000.0).powi(3)
                + 0.01 * (r.next_f64() - 0.5),
        );
    }
    synthetic_database(
        &dir.join("db"),
        &run_ids,
        &[
            ("ice_speed_rpm", speed),
            ("ice_torque_nm", torque),
            ("ice_power_kw", power),
            ("ice_on", vec![1.0; n]),
            ("fuel_rate_gps", fuel),
        ],
    )
}

const SMALL_FOREST: &str = "[fit.forest]\ntrees = 10\nmax_rows = 4000\nmin_samples_leaf = 10\n\
                            bootstrap_resamples = 3\nbootstrap_trees = 2\n";

fn fit_pipeline(dir: &Path, model: &str) -> PathBuf {
    pipeline_file(
        dir,
        &["ice_torque_nm"],
        &format!(
            "[fit]\nmodel = \"{model}\"\nfolds = 5\nseed = 3\nbootstrap_resamples = 10\n\n{SMALL_FOREST}"
        ),
    )
}

#[test]
fn best_chooses_the_forest_on_a_nonlinear_function_by_held_out_run_error() {
    let dir = tempfile::tempdir().unwrap();
    let db = nonlinear_database(dir.path());
    let features = features_file(dir.path(), &["ice_torque_nm"]);
    let p = fit_pipeline(dir.path(), "best");
    let out = dir.path().join("best/model.json");
    let stdout = fit_model(&db, &features, &out, &["--pipeline", s(&p)]);
    assert!(stdout.contains("lowest, chosen"), "{stdout}");
    let m = json(&out);
    let cv = m["cv_errors"].as_object().unwrap();
    let mse = |k: &str| cv[k]["mse_mean"].as_f64().unwrap();
    assert_eq!(
        cv.keys().collect::<Vec<_>>(),
        ["forest", "mlr", "willans"],
        "{m:#}"
    );
    // Same folds: by run, 5 of them, every row held out once.
    for h in cv.values() {
        assert_eq!(h["grouped_by_run"], true);
        assert_eq!(h["k"], 5);
        assert_eq!(h["n_rows"], 9000);
    }
    assert!(mse("forest") < 0.5 * mse("willans"), "{cv:?}");
    assert!(mse("willans") < mse("mlr"), "{cv:?}");
    // The lowest one is the one fitted, and the record says why.
    let lowest = lowest_cv_error(&cv).0;
    assert_eq!(m["model"], lowest.as_str());
    assert_eq!(m["fit"]["model"], "best");
    assert!(m["forest"].is_object() && m["held_out"]["mse_mean"] == cv["forest"]["mse_mean"]);
    assert_eq!(m["clamp_at_zero"], true);
    assert_eq!(
        m["bootstrap"]["resamples"], 3,
        "[fit.forest] bootstrap_resamples"
    );

    // A single kind records every kind's error beside its own.
    let out_mlr = dir.path().join("mlr/model.json");
    let mlr = fit_pipeline(dir.path(), "mlr");
    fit_model(&db, &features, &out_mlr, &["--pipeline", s(&mlr)]);
    let m2 = json(&out_mlr);
    assert_eq!(m2["model"], "mlr");
    assert_eq!(m2["cv_errors"], m["cv_errors"]);
    assert_eq!(m2["stats"]["mse_mean"], cv["mlr"]["mse_mean"]);
}

#[test]
fn a_forest_model_json_round_trips_and_is_deterministic() {
    let dir = tempfile::tempdir().unwrap();
    let db = nonlinear_database(dir.path());
    let features = features_file(dir.path(), &["ice_torque_nm"]);
    let p = fit_pipeline(dir.path(), "forest");
    let a = dir.path().join("a/model.json");
    let b = dir.path().join("b/model.json");
    fit_model(&db, &features, &a, &["--pipeline", s(&p)]);
    fit_model(&db, &features, &b, &["--pipeline", s(&p)]);
    assert_eq!(fs::read(&a).unwrap(), fs::read(&b).unwrap(), "same seed");
    // One type writes and reads it: read back, a forest's model.json writes
    // the same JSON.
    let (typed, _) =
        <ptverify::rank::model::ModelFile as ptverify::io::versioned::VersionedFile>::read(&a)
            .unwrap();
    assert!(matches!(
        typed.body,
        ptverify::rank::model::ModelBody::Forest(_)
    ));
    let text: serde_json::Value = serde_json::from_slice(&fs::read(&a).unwrap()).unwrap();
    assert_eq!(serde_json::to_value(&typed).unwrap(), text);

    // rank's reader gets the forest and its resamples back, and estimates
    // what the in-process fit estimates.
    let (model, _) = Model::read(&a).unwrap();
    assert_eq!(model.model, "forest");
    assert_eq!(
        model.regressors,
        ["ice_speed_rpm", "ice_torque_nm", "ice_power_kw"]
    );
    assert_eq!(model.bootstrap.as_ref().unwrap().forests.len(), 3);
    let spec = Pipeline::load(&p).unwrap().file.fit;
    let direct = fit_surrogate(
        &Database::open(&db).unwrap(),
        &[],
        "fuel_rate_gps",
        &spec,
        false,
    )
    .unwrap();
    let Fitted::Forest(f) = &direct.fitted else {
        panic!("not a forest")
    };
    let speed = vec![1200.0, 2500.0, 3900.0, 800.0];
    let torque = vec![10.0, 150.0, 60.0, -20.0];
    let power: Vec<f64> = speed
        .iter()
        .zip(&torque)
        .map(|(s, t)| s * t * std::f64::consts::PI / 30.0 / 1000.0)
        .collect();
    let data = CandidateData {
        n_steps: 4,
        series: vec![
            ("ice_speed_rpm".into(), speed.clone()),
            ("ice_torque_nm".into(), torque.clone()),
            ("ice_power_kw".into(), power.clone()),
        ],
        constants: vec![],
    };
    let est = estimate(&model, &data).unwrap();
    assert_eq!(est, f.forest.predict(&[speed, torque, power]).unwrap());
    assert!(est.iter().all(|&v| v >= 0.0));

    // Another seed, another forest.
    let c = dir.path().join("c/model.json");
    let p2 = pipeline_file(
        dir.path(),
        &["ice_torque_nm"],
        &format!("[fit]\nmodel = \"forest\"\nseed = 4\nbootstrap_resamples = 10\n\n{SMALL_FOREST}"),
    );
    fit_model(&db, &features, &c, &["--pipeline", s(&p2)]);
    let (other, _) = Model::read(&c).unwrap();
    assert_ne!(estimate(&other, &data).unwrap(), est);
}

#[test]
fn rank_judges_a_candidate_with_a_forest_and_its_intervals() {
    let dir = tempfile::tempdir().unwrap();
    let db = small_database(dir.path());
    let features = features_file(dir.path(), &["ice_torque_nm"]);
    let p = fit_pipeline(dir.path(), "forest");
    let model = dir.path().join("model.json");
    fit_model(&db, &features, &model, &["--pipeline", s(&p)]);
    let out = dir.path().join("rank");
    ok(&ptverify(&[
        "rank",
        "--model",
        s(&model),
        "--vehicle",
        DEFAULT_VEHICLE,
        "--factor",
        "mass_scale=1.05",
        "--out",
        s(&out),
        "--quiet",
    ]));
    let r = json(&out.join("ranking.json"));
    assert_eq!(r["model"]["kind"], "forest");
    let nccp = r["nccp"].as_f64().unwrap();
    assert!(nccp > 0.5 && nccp <= 1.0, "{r:#}");
    assert_eq!(r["score"].as_u64().unwrap(), (10.0 * nccp).round() as u64);
    let iv = &r["interval"];
    assert_eq!(iv["resamples"], 3, "{r:#}");
    assert!(iv["nccp"][0].as_f64().unwrap() <= iv["nccp"][1].as_f64().unwrap());
    let est = read_parquet(&out.join("ranking.parquet"), &["fuel_rate_est_gps"]);
    assert!(est[0].iter().all(|&v| v >= 0.0));
    assert!(est[0].iter().any(|&v| v > 0.0));
}

#[test]
fn a_malformed_fit_model_names_the_key_and_the_allowed_values() {
    let dir = tempfile::tempdir().unwrap();
    let db = nonlinear_database(dir.path());
    let features = features_file(dir.path(), &["ice_torque_nm"]);
    let p = pipeline_file(dir.path(), &["ice_torque_nm"], "[fit]\nmodel = \"gbm\"\n");
    let out = dir.path().join("model.json");
    fails(
        &fit_command(&db, &features, &out, &["--pipeline", s(&p)]),
        &[
            "[fit] model",
            "`gbm`",
            "\"mlr\", \"willans\", \"forest\", \"best\"",
            "pipeline.toml",
        ],
    );
    assert!(!out.exists());
    let p = pipeline_file(dir.path(), &["ice_torque_nm"], "[fit.forest]\ntrees = 0\n");
    fails(
        &fit_command(&db, &features, &out, &["--pipeline", s(&p)]),
        &["[fit.forest]", "trees = 0"],
    );
}
