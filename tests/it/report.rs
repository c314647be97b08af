//! `ptverify report` on shipped examples: every expected section and plot is
//! there, the numbers in the tables equal the stage outputs, and (where a
//! Chromium is installed, always in CI) a headless browser renders the page
//! to a screenshot that is not blank.

use crate::support::ptverify;
use std::fs;
use std::path::Path;
use std::process::Command;

fn simulate(vehicle: &str, cycle: &str, out: &Path) {
    let o = ptverify(&[
        "simulate",
        "--vehicle",
        vehicle,
        "--cycle",
        cycle,
        "--out",
        out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

/// The value of the table cell `data-key="key"` in section `section_id`.
fn cell(html: &str, section_id: &str, key: &str) -> String {
    let start = html
        .find(&format!("<section id=\"{section_id}\">"))
        .unwrap_or_else(|| panic!("no section {section_id}"));
    let end = html[start..].find("</section>").unwrap() + start;
    let sec = &html[start..end];
    let needle = format!("data-key=\"{key}\">");
    let at = sec
        .find(&needle)
        .unwrap_or_else(|| panic!("no cell {key} in {section_id}"))
        + needle.len();
    sec[at..at + sec[at..].find('<').unwrap()].to_string()
}

fn report_of_shipped_examples(dir: &Path) -> String {
    simulate(
        "data/vehicles/default.toml",
        "wltc3b",
        &dir.join("runs/default_wltc3b"),
    );
    simulate(
        "data/vehicles/camry_2018.toml",
        "udds",
        &dir.join("runs/camry_udds"),
    );
    let d3 = "data/measured/anl_d3_2018_toyota_camry";
    let compare_out = dir.join("runs/compare_udds");
    let o = ptverify(&[
        "compare",
        "--vehicle",
        "data/vehicles/camry_2018.toml",
        "--channels",
        &format!("{d3}/channels.toml"),
        "--measured",
        &format!("{d3}/udds_hot_61811012.csv"),
        "--out",
        compare_out.to_str().unwrap(),
        "-q",
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = dir.join("report.html");
    let o = ptverify(&[
        "report",
        dir.join("runs").to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    fs::read_to_string(out).unwrap()
}

#[test]
fn report_holds_every_section_plot_and_the_stage_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let html = report_of_shipped_examples(dir.path());
    assert!(html.starts_with("<!DOCTYPE html>"));
    // Self-contained: no scripts, no external resources.
    // (The SVG namespace URI is a name, not a resource.)
    let without_ns = html.replace("xmlns=\"http://www.w3.org/2000/svg\"", "");
    for forbidden in [
        "<script", "http://", "https://", "<link", "@import", "src=\"", "url(",
    ] {
        assert!(
            !without_ns.contains(forbidden),
            "report contains {forbidden}"
        );
    }
    // Sections are in path order: camry_udds, then default_wltc3b.
    assert_eq!(html.matches("<section id=\"simulation-").count(), 2);
    let plots = |section: &str| -> Vec<String> {
        let start = html.find(&format!("<section id=\"{section}\">")).unwrap();
        let end = html[start..].find("</section>").unwrap() + start;
        html[start..end]
            .match_indices("data-plot=\"")
            .map(|(i, m)| {
                html[start + i + m.len()..]
                    .split('"')
                    .next()
                    .unwrap()
                    .to_string()
            })
            .collect()
    };
    let hybrid = plots("simulation-1");
    for p in [
        "speed",
        "gears",
        "soc",
        "fuel_rate",
        "fuel_cum",
        "state_strip",
        "bsfc_map",
    ] {
        assert!(
            hybrid.contains(&p.to_string()),
            "hybrid section lacks plot {p}: {hybrid:?}"
        );
    }
    let comparison = plots("comparison-0");
    for p in [
        "fuel_rate_gps_time",
        "fuel_rate_gps_scatter",
        "fuel_cum_g_time",
        "speed_kmh_time",
    ] {
        assert!(
            comparison.contains(&p.to_string()),
            "comparison section lacks plot {p}: {comparison:?}"
        );
    }
    let compare: serde_json::Value = serde_json::from_str(
        &fs::read_to_string(dir.path().join("runs/compare_udds/compare.json")).unwrap(),
    )
    .unwrap();
    assert_eq!(
        cell(&html, "comparison-0", "fuel_deviation_pct"),
        format!(
            "{:.2}",
            compare["cycle_fuel_l"]["deviation_pct"].as_f64().unwrap()
        )
    );
    assert_eq!(
        cell(&html, "comparison-0", "fuel_meas_l"),
        format!(
            "{:.4}",
            compare["cycle_fuel_l"]["measured"].as_f64().unwrap()
        )
    );
    // Rows are coloured by the 0.9 NCCP acceptance line.
    assert!(html.contains("<tr class=\"pass\"><td>speed_kmh</td>"));
    let camry = plots("simulation-0");
    assert!(
        !camry.contains(&"soc".to_string()),
        "a conventional car has no SoC plot"
    );
    assert!(camry.contains(&"bsfc_map".to_string()));
    assert_eq!(
        html.matches("<svg").count(),
        hybrid.len() + camry.len() + comparison.len()
    );
    // Axes carry units; the map's legend says what the shading is.
    assert!(
        html.contains("speed [km/h]")
            && html.contains("fuel rate [g/s]")
            && html.contains("BSFC [g/kWh]")
    );

    // Numbers in the tables equal the stage outputs.
    for (section, run) in [
        ("simulation-0", "camry_udds"),
        ("simulation-1", "default_wltc3b"),
    ] {
        let summary: serde_json::Value = serde_json::from_str(
            &fs::read_to_string(dir.path().join("runs").join(run).join("summary.json")).unwrap(),
        )
        .unwrap();
        for (key, digits) in [
            ("fuel_l", 3),
            ("fuel_l_per_100km", 2),
            ("distance_km", 3),
            ("engine_starts", 0),
            ("gear_shifts", 0),
        ] {
            let expected = format!("{:.*}", digits, summary[key].as_f64().unwrap());
            assert_eq!(cell(&html, section, key), expected, "{section} {key}");
        }
    }
}

#[test]
fn report_without_stage_outputs_is_an_error() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("r.html");
    let o = ptverify(&[
        "report",
        dir.path().to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(String::from_utf8_lossy(&o.stderr).contains("no stage outputs found"));
    assert!(!out.exists());
}

/// Headless Chromium renders the report and the screenshot is not blank.
/// Runs where `chromium` is installed; CI installs it and sets
/// PTVERIFY_BROWSER=1, under which a missing browser is a failure.
#[test]
fn report_renders_in_headless_chromium() {
    let required = std::env::var("PTVERIFY_BROWSER")
        .map(|v| v == "1")
        .unwrap_or(false);
    let chromium = ["/usr/bin/chromium", "/usr/bin/chromium-browser"]
        .into_iter()
        .find(|p| Path::new(p).exists());
    let Some(chromium) = chromium else {
        assert!(!required, "PTVERIFY_BROWSER=1 but no chromium is installed");
        eprintln!("SKIPPED: no chromium installed (CI installs it and sets PTVERIFY_BROWSER=1)");
        return;
    };
    let dir = tempfile::tempdir().unwrap();
    report_of_shipped_examples(dir.path());
    let shot = dir.path().join("shot.png");
    let profile = dir.path().join("profile");
    let o = Command::new(chromium)
        .args([
            "--headless",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--hide-scrollbars",
            &format!("--user-data-dir={}", profile.display()),
            "--window-size=1000,1400",
            &format!("--screenshot={}", shot.display()),
            &format!("file://{}", dir.path().join("report.html").display()),
        ])
        .output()
        .expect("start chromium");
    assert!(
        shot.exists(),
        "no screenshot; chromium said: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let decoder = png::Decoder::new(fs::File::open(&shot).unwrap());
    let mut reader = decoder.read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size()];
    let info = reader.next_frame(&mut buf).unwrap();
    let pixels = &buf[..info.buffer_size()];
    let channels = info.color_type.samples();
    let distinct: std::collections::BTreeSet<&[u8]> = pixels.chunks(channels).collect();
    let non_white = pixels
        .chunks(channels)
        .filter(|p| p.iter().take(3).any(|&c| c < 200))
        .count();
    assert!(
        distinct.len() > 50,
        "screenshot has only {} colours",
        distinct.len()
    );
    assert!(
        non_white > pixels.len() / channels / 100,
        "screenshot is almost blank ({non_white} dark pixels)"
    );
}

/// The ranking model's stages (select-features, fit, rank) each get their
/// section, with the numbers of their JSON outputs.
#[test]
fn report_draws_the_ranking_model_stages() {
    use crate::support::ranking::{json, ok, pipeline_file, s};
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let extra = "[sweep]\ndesign = \"full-factorial\"\n[[sweep.factors]]\nname = \"mass_scale\"\nlevels = [0.9, 1.1]\n[[sweep.factors]]\nname = \"ice_torque_scale\"\nlevels = [0.9, 1.1]\n[[sweep.factors]]\nname = \"em_torque_scale\"\nlevels = [0.9, 1.1]\n\n[fit]\nfolds = 5\nseed = 1\n\n[[rank.candidates]]\nname = \"simulation 1\"\nfactors = { ice_torque_scale = 1.1, mass_scale = 0.9 }\n";
    let p = pipeline_file(d, &["test_mass_kg", "ice_torque_nm", "em_torque_nm"], extra);
    let out = d.join("out");
    ok(&ptverify(&["run", s(&p)]));
    let html_path = d.join("report.html");
    ok(&ptverify(&["report", s(&out), "--out", s(&html_path)]));
    let html = fs::read_to_string(&html_path).unwrap();
    for id in ["simulation-0", "features-0", "model-0", "ranking-0"] {
        assert!(
            html.contains(&format!("<section id=\"{id}\">")),
            "no section {id}"
        );
    }
    for plot in ["lasso_cv", "lasso_path", "ranking_trace"] {
        assert!(
            html.contains(&format!("data-plot=\"{plot}\"")),
            "no plot {plot}"
        );
    }
    let features = json(&out.join("features.json"));
    assert_eq!(
        cell(&html, "features-0", "lambda_1se"),
        format!("{:.4e}", features["lambda_1se"].as_f64().unwrap())
    );
    let selected: Vec<&str> = features["selected"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(cell(&html, "features-0", "selected"), selected.join(", "));
    let model = json(&out.join("model.json"));
    assert_eq!(
        cell(&html, "model-0", "rmse"),
        format!("{:.4}", model["stats"]["rmse"].as_f64().unwrap())
    );
    let ranking = json(&out.join("ranking/ranking.json"));
    for c in ranking["candidates"].as_array().unwrap() {
        assert!(
            html.contains(&format!("<td>{:.4}</td>", c["nccp"].as_f64().unwrap())),
            "NCCP of {} not in the table",
            c["name"]
        );
        assert!(html.contains(&format!("<td>{}</td>", c["verdict"].as_str().unwrap())));
    }
}

/// A summary.json of the wrong shape is an error naming the file
/// (not a table of "n/a"), and a folder holding part of a stage's outputs is
/// an error naming the folder and the missing file, not skipped.
#[test]
fn report_refuses_malformed_and_incomplete_stage_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let run = dir.path().join("runs/a");
    simulate("data/vehicles/default.toml", "hwfet", &run);
    let out = dir.path().join("report.html");
    let report = || {
        ptverify(&[
            "report",
            dir.path().join("runs").to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
    };
    assert!(report().status.success());
    fs::remove_file(&out).unwrap();

    let summary = run.join("summary.json");
    let good = fs::read_to_string(&summary).unwrap();
    fs::write(&summary, r#"{"version": 1, "config_hash": "x", "fuel": 3}"#).unwrap();
    let o = report();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "a summary of the wrong shape was accepted"
    );
    assert!(
        err.contains("summary.json") && err.contains("malformed summary file"),
        "{err}"
    );
    assert!(!out.exists());
    fs::write(&summary, good).unwrap();

    // A second folder with a summary but no trace.
    let half = dir.path().join("runs/b");
    fs::create_dir_all(&half).unwrap();
    fs::copy(&summary, half.join("summary.json")).unwrap();
    let o = report();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success(), "an incomplete folder was skipped");
    assert!(
        err.contains("runs/b") && err.contains("without trace.parquet"),
        "{err}"
    );
    assert!(!out.exists());
}

/// The section titles tell apart two simulations of one vehicle
/// on one cycle, and comparisons against the same test file as one trace and
/// as two repeats.
#[test]
fn report_titles_tell_the_runs_apart() {
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs");
    simulate("data/vehicles/default.toml", "hwfet", &runs.join("first"));
    simulate("data/vehicles/default.toml", "hwfet", &runs.join("second"));
    let d3 = "data/measured/anl_d3_2018_toyota_camry";
    for (name, split) in [("hwfet", "1"), ("hwfet_repeats", "2")] {
        let o = ptverify(&[
            "compare",
            "--vehicle",
            "data/vehicles/camry_2018.toml",
            "--channels",
            &format!("{d3}/channels.toml"),
            "--measured",
            &format!("{d3}/hwfet_x2_61811013.csv"),
            "--split-repeats",
            split,
            "--out",
            runs.join(name).to_str().unwrap(),
            "-q",
        ]);
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    }
    let out = dir.path().join("report.html");
    let o = ptverify(&[
        "report",
        runs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let html = fs::read_to_string(&out).unwrap();
    // The answer opens the page; then a section per output.
    let titles: Vec<&str> = html
        .split("<h2")
        .skip(1)
        .map(|h| &h[h.find('>').unwrap() + 1..h.find("</h2>").unwrap()])
        .filter(|t| *t != "The answer")
        .collect();
    assert_eq!(titles.len(), 4, "{titles:?}");
    let distinct: std::collections::BTreeSet<&&str> = titles.iter().collect();
    assert_eq!(distinct.len(), 4, "two sections share a title: {titles:?}");
    assert!(
        titles.iter().any(|t| t.contains("as 2 repeats")),
        "{titles:?}"
    );
}

const CALIBRATION_PARAMS: &str = r#"
seed = 5
max_evaluations = 10
[[parameter]]
key = "engine.idle_fuel_rate_gps"
min = 0.10
max = 0.35
[[parameter]]
key = "engine.fuel_cut_delay_s"
min = 0.0
max = 4.0
[objective]
cycle_fuel = 1.0
fuel_rate_nccp = 1.0
"#;

/// A calibration folder (fitted on hot UDDS + HWFET, cross-validated) gets a
/// section whose tables hold calibration.json's numbers and a convergence
/// plot; a calibration folder missing a file is an error naming it.
#[test]
fn report_draws_a_calibration_and_refuses_an_incomplete_one() {
    use crate::support::ranking::{json, ok, s};
    let dir = tempfile::tempdir().unwrap();
    let d3 = "data/measured/anl_d3_2018_toyota_camry";
    let params = dir.path().join("params.toml");
    fs::write(&params, CALIBRATION_PARAMS).unwrap();
    let cal = dir.path().join("runs/camry_cal");
    ok(&ptverify(&[
        "calibrate",
        "--vehicle",
        "data/vehicles/camry_2018.toml",
        "--channels",
        &format!("{d3}/channels.toml"),
        "--measured",
        &format!("{d3}/udds_hot_61811012.csv"),
        "--measured",
        &format!("{d3}/hwfet_x2_61811013.csv"),
        "--params",
        s(&params),
        "--cross-validate",
        "--out",
        s(&cal),
        "--quiet",
    ]));
    let out = dir.path().join("report.html");
    let runs = dir.path().join("runs");
    ok(&ptverify(&["report", s(&runs), "--out", s(&out)]));
    let html = fs::read_to_string(&out).unwrap();
    let start = html
        .find("<section id=\"calibration-0\">")
        .expect("no calibration section");
    let sec = &html[start..start + html[start..].find("</section>").unwrap()];
    assert_eq!(
        sec.matches("data-plot=\"calibration_convergence\"").count(),
        1
    );
    assert!(sec.contains("log10(objective) [-]") && sec.contains("best so far"));

    let j = json(&cal.join("calibration.json"));
    assert_eq!(
        cell(&html, "calibration-0", "objective_optimum"),
        format!("{:.6}", j["objective_optimum"].as_f64().unwrap())
    );
    // The parameter table: one row per parameter with its bounds, start, optimum.
    for p in j["parameters"].as_array().unwrap() {
        let v = |k: &str| format!("<td>{:.4}</td>", p[k].as_f64().unwrap());
        let row = format!(
            "<td>{}</td>{}{}{}{}",
            p["key"].as_str().unwrap(),
            v("min"),
            v("max"),
            v("start"),
            v("optimum")
        );
        assert!(sec.contains(&row), "no row {row}");
    }
    // Before and after, for the fitted and the left-out tests.
    let before_after = |set: &str, test: &str, quantity: &str, b: f64, a: f64, d: usize| {
        format!("<td>{set}</td><td>{test}</td><td>{quantity}</td><td>{b:.d$}</td><td>{a:.d$}</td>")
    };
    for t in j["fitted"].as_array().unwrap() {
        let row = before_after(
            "fitted",
            t["test"].as_str().unwrap(),
            "fuel-rate NCCP [-]",
            t["before"]["fuel_rate_nccp"].as_f64().unwrap(),
            t["after"]["fuel_rate_nccp"].as_f64().unwrap(),
            4,
        );
        assert!(sec.contains(&row), "no row {row}");
    }
    let cv = j["cross_validation"].as_array().unwrap();
    assert_eq!(cv.len(), 2);
    for t in cv {
        let row = before_after(
            "left out",
            t["left_out"].as_str().unwrap(),
            "cycle fuel deviation [%]",
            t["before"]["cycle_fuel_pct"].as_f64().unwrap(),
            t["after"]["cycle_fuel_pct"].as_f64().unwrap(),
            2,
        );
        assert!(sec.contains(&row), "no row {row}");
    }
    // The Camry tests have no coolant channel: no coolant row.
    assert!(!sec.contains("coolant RMSE"));

    // Without its history the folder is an error naming folder and file.
    fs::remove_file(&out).unwrap();
    fs::remove_file(cal.join("history.parquet")).unwrap();
    let o = ptverify(&["report", s(&runs), "--out", s(&out)]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success(),
        "an incomplete calibration was accepted"
    );
    assert!(
        err.contains("camry_cal")
            && err.contains("without history.parquet")
            && err.contains("ptverify calibrate"),
        "{err}"
    );
    assert!(!out.exists());
}
