//! The report section of one `compare` output: the simulation driven by the
//! measured speed against the test (thesis figures 6.1-6.4, tables 3.2 and 6.1).

use std::path::Path;

use crate::compare::CompareFile;
use crate::error::Result;
use crate::io::frame::{f64_column, has_column, read_parquet, str_column};
use crate::io::versioned::VersionedFile;
use crate::report::html::{num, Section};
use crate::report::svg::{xy_chart, Kind, Series, PALETTE};

pub fn section(dir: &Path, index: usize) -> Result<Section> {
    // Read by the type that wrote it: a file of another shape or version is
    // an error naming the file, not a table of "n/a".
    let (j, _) = CompareFile::read(&dir.join("compare.json"))?;
    let measured: Vec<String> = j.measured.iter().map(|m| m.file.clone()).collect();
    // The test files and repeats in the title: the comparisons of one
    // vehicle (UDDS, HWFET, HWFET as two repeats) are told apart.
    let n_repeats = j.n_repeats;
    let mut sec = Section::new(
        format!("comparison-{index}"),
        format!(
            "Comparison with test: {} on {}{} ({} strategy) — {}",
            j.vehicle,
            measured.join(", "),
            if n_repeats > 1 {
                format!(" as {n_repeats} repeats")
            } else {
                String::new()
            },
            j.strategy,
            dir.display()
        ),
    );
    sec.paragraph(&format!(
        "From {}. Measured: {}. The measured speed is the cycle (thesis 4.7); simulation aligned to the test by a lag of {} s.",
        dir.display(),
        measured.join(", "),
        serde_json::to_string(&j.alignment_lags_s).unwrap_or_default()
    ));
    if let Some(t) = &j.trust {
        crate::report::statement::statement_table(&mut sec, &t.statement, t.measured_error_pct);
    }
    let fuel = &j.cycle_fuel_l;
    let nan = |v: Option<f64>| v.unwrap_or(f64::NAN);
    sec.key_values(
        "Cycle fuel",
        &[
            ("fuel_sim_l", "simulated [L]", num(nan(fuel.simulated), 4)),
            ("fuel_meas_l", "measured [L]", num(nan(fuel.measured), 4)),
            (
                "fuel_deviation_pct",
                "deviation [%]",
                num(nan(fuel.deviation_pct), 2),
            ),
            (
                "fuel_n_std",
                "test standard deviations from the mean",
                num(nan(fuel.n_std), 2),
            ),
        ],
    );

    // Time signals (table 6.1 / 3.3), coloured by the 0.9 NCCP acceptance line.
    let mp = dir.join("metrics.parquet");
    let m = read_parquet(&mp)?;
    let signals = str_column(&m, "signal", &mp)?;
    let col = |n: &str| f64_column(&m, n, &mp);
    let (nccp, lag, rho, mre, rmse) = (
        col("nccp")?,
        col("lag_s")?,
        col("pearson")?,
        col("mre")?,
        col("rmse")?,
    );
    let nccp_dm = if has_column(&m, "nccp_demeaned") {
        col("nccp_demeaned")?
    } else {
        vec![f64::NAN; signals.len()]
    };
    let strength = if has_column(&m, "strength") {
        str_column(&m, "strength", &mp)?
    } else {
        vec![String::new(); signals.len()]
    };
    let pass = col("pass")?;
    let rows: Vec<(Vec<String>, &str)> = (0..signals.len())
        .map(|i| {
            (
                vec![
                    signals[i].clone(),
                    num(nccp[i], 4),
                    num(nccp_dm[i], 4),
                    num(lag[i], 0),
                    num(rho[i], 4),
                    strength[i].clone(),
                    num(100.0 * mre[i], 2),
                    num(rmse[i], 4),
                    if pass[i] > 0.5 {
                        "yes".into()
                    } else {
                        "no".into()
                    },
                ],
                if pass[i] > 0.5 { "pass" } else { "fail" },
            )
        })
        .collect();
    sec.table(
        "Time signals (thesis table 6.1), pass at NCCP >= 0.9",
        "metrics",
        &[
            "signal",
            "NCCP",
            "NCCP demeaned",
            "lag [s]",
            "Pearson",
            "strength",
            "RE [%]",
            "RMSE",
            "pass",
        ],
        &rows,
    );

    // Integrated quantities side by side (table 3.2).
    let rows: Vec<(Vec<String>, &str)> = j
        .integrated
        .iter()
        .filter(|(_, v)| v.simulated.is_some())
        .map(|(k, v)| {
            (
                vec![
                    format!("{k} [{}]", v.unit),
                    num(nan(v.simulated), 3),
                    num(nan(v.measured), 3),
                    num(nan(v.deviation_pct), 2),
                    num(nan(v.n_std), 2),
                ],
                "",
            )
        })
        .collect();
    sec.table(
        "Cycle-integrated quantities (thesis table 3.2)",
        "integrated",
        &[
            "quantity",
            "simulated",
            "measured",
            "deviation [%]",
            "test std from mean",
        ],
        &rows,
    );

    // Plots of the first repeat.
    let ap = dir.join("aligned.parquet");
    let a = read_parquet(&ap)?;
    let t = f64_column(&a, "t_s", &ap)?;
    let keep: Vec<usize> = if has_column(&a, "repeat") {
        let r = f64_column(&a, "repeat", &ap)?;
        (0..t.len()).filter(|&i| r[i] == r[0]).collect()
    } else {
        (0..t.len()).collect()
    };
    let pts = |x: &[f64], y: &[f64]| {
        keep.iter()
            .map(|&i| (x[i], y[i]))
            .filter(|p| p.1.is_finite())
            .collect::<Vec<_>>()
    };
    for (signal, title, unit, figure) in [
        (
            "fuel_rate_gps",
            "Fuel rate, simulated and measured",
            "fuel rate [g/s]",
            "Thesis figure 6.2.",
        ),
        (
            "fuel_cum_g",
            "Cumulative fuel, simulated and measured",
            "fuel [g]",
            "Fuel from the start of the compared window.",
        ),
        (
            "soc",
            "State of charge, simulated and measured",
            "SoC [-]",
            "Thesis figure 6.1.",
        ),
        (
            "speed_kmh",
            "Vehicle speed, simulated and measured",
            "speed [km/h]",
            "The simulation follows the measured speed.",
        ),
    ] {
        let (sim_c, meas_c) = (format!("{signal}_sim"), format!("{signal}_meas"));
        if !(has_column(&a, &sim_c) && has_column(&a, &meas_c)) {
            continue;
        }
        let (sim, meas) = (f64_column(&a, &sim_c, &ap)?, f64_column(&a, &meas_c, &ap)?);
        let series = vec![
            Series::new("measured", pts(&t, &meas), Kind::Line, PALETTE[7]),
            Series::new("simulated", pts(&t, &sim), Kind::Line, PALETTE[1]),
        ];
        sec.figure(
            &format!("{signal}_time"),
            &xy_chart(title, "t [s]", unit, &series, 280, false)?,
            figure,
        );
        if signal == "fuel_rate_gps" || signal == "soc" {
            let scatter = vec![Series::new(
                "steps",
                pts(&meas, &sim),
                Kind::Points,
                PALETTE[0],
            )];
            sec.figure(
                &format!("{signal}_scatter"),
                &xy_chart(
                    &format!("{title}: scatter"),
                    &format!("measured {unit}"),
                    &format!("simulated {unit}"),
                    &scatter,
                    420,
                    true,
                )?,
                "Each step, simulated against measured, with the 1:1 line.",
            );
        }
    }
    Ok(sec)
}
