//! The trust statement in the report: at the top of a simulation,
//! comparison or ranking section whose stage ran with `--trust DIR`
//! ([`statement_table`]), and the section of a `trust fit` / `trust
//! validate` output folder ([`section`]): coverage per test, width against
//! the no-feature baseline, the verdicts, the reliability diagram of
//! P(|error| ≤ tol) and the expected against the real error per car.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::frame::{f64_column, read_parquet, str_column};
use crate::io::versioned::VersionedFile;
use crate::report::html::{num, Section};
use crate::report::svg::{xy_chart, Kind, Series, PALETTE};
use crate::trust::file::{TrustRecord, TrustValidationFile};
use crate::trust::validation::Metrics;

/// The statement as a key-value table (`data-key` = the column names the
/// stages write), with the measured error beside it when there is one.
pub fn statement_table(sec: &mut Section, t: &TrustRecord, measured_error_pct: Option<f64>) {
    let mut rows = vec![
        (
            "expected_error_pct",
            "expected error [%]",
            format!("{:+.1}", t.expected_error_pct),
        ),
        (
            "interval_lo_pct",
            "interval, low [%]",
            format!("{:+.1}", t.interval_lo_pct),
        ),
        (
            "interval_hi_pct",
            "interval, high [%]",
            format!("{:+.1}", t.interval_hi_pct),
        ),
        (
            "p_within_tolerance",
            "P(|error| ≤ tolerance)",
            num(t.p_within_tolerance, 2),
        ),
        (
            "trust_verdict",
            "verdict",
            t.trust_verdict.as_str().to_string(),
        ),
    ];
    if let Some(e) = measured_error_pct {
        rows.push((
            "measured_error_pct",
            "the test's error [%]",
            format!("{e:+.2}"),
        ));
    }
    let unseen = if t.unseen.is_empty() {
        String::new()
    } else {
        format!("; the evidence never had {}", t.unseen.join(", "))
    };
    sec.key_values(
        &format!(
            "Trust statement (before any test): expected error ± a {:.0} % interval, P(|error| ≤ {} %) and the verdict, from {} (test {}{unseen})",
            100.0 * t.level,
            t.tolerance_pct,
            t.model,
            if t.test.is_empty() { "?" } else { &t.test },
        ),
        &rows,
    );
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or("–".to_string(), |x| num(x, digits))
}

/// The section of a trust stage's output folder (`trust_validation.json`
/// and `trust_validation.parquet`).
pub fn section(dir: &Path, index: usize) -> Result<Section> {
    let json_path = dir.join("trust_validation.json");
    let (v, _) = TrustValidationFile::read(&json_path)?;
    let s = &v.settings;
    let mut sec = Section::new(
        format!("trust-{index}"),
        format!(
            "Trust statement checked on makes it never saw (trust) — {}",
            dir.display()
        ),
    );
    sec.paragraph(&format!(
        "From {}: {} evidence rows ({} vehicles, {} makes; error column {}), grouped {}-fold over makes, the whole fit redone inside each fold; level {}, tolerance ±{} %, false-reliable level q = {}. Baseline: no features, [−Q, Q] with Q the pooled |error| quantile of the test.",
        dir.display(),
        v.evidence.rows,
        v.evidence.vehicles,
        v.evidence.makes,
        v.evidence.error_column,
        s.validation_folds,
        s.level,
        s.tolerance_pct,
        s.false_reliable
    ));
    let nominal = s.level;
    let mut rows = Vec::new();
    for (test, m) in &v.summaries {
        let w = |x: &Metrics| x.mean_width_pct;
        let narrower = match (w(&m.trust), w(&m.baseline)) {
            (Some(a), Some(b)) if b > 0.0 => Some(100.0 * (1.0 - a / b)),
            _ => None,
        };
        let ok = (m.trust.coverage - nominal).abs() <= 0.03;
        rows.push((
            vec![
                test.clone(),
                m.rows.to_string(),
                format!(
                    "{} / {}",
                    num(m.trust.coverage, 2),
                    num(m.baseline.coverage, 2)
                ),
                format!("{} / {}", opt(w(&m.trust), 1), opt(w(&m.baseline), 1)),
                opt(narrower, 0),
                format!("{} / {}", num(m.trust.brier, 3), num(m.baseline.brier, 3)),
                m.trust_selection.reliable.to_string(),
                opt(m.trust_selection.false_reliable_rate, 2),
                format!(
                    "{} of {}",
                    opt(m.trust_selection.accurate_called_reliable, 2),
                    m.accurate
                ),
                m.out_of_domain.to_string(),
            ],
            if ok { "pass" } else { "fail" },
        ));
    }
    sec.table(
        &format!(
            "Out of fold per test (green: coverage within ±0.03 of {nominal}); width in percentage points"
        ),
        "trust_validation",
        &[
            "test",
            "rows",
            "coverage: trust / baseline",
            "mean width: trust / baseline",
            "narrower than baseline [%]",
            "Brier: trust / baseline",
            "called reliable",
            "false-reliable rate",
            "accurate called reliable",
            "out of domain",
        ],
        &rows,
    );
    // The reliability diagram of P(|error| <= tol), all rows.
    if let Some(all) = v.summaries.get("all") {
        let pts = |m: &Metrics| -> Vec<(f64, f64)> {
            m.reliability
                .iter()
                .map(|b| (b.mean_p, b.observed))
                .collect()
        };
        let series = vec![
            Series::new("trust", pts(&all.trust), Kind::Points, PALETTE[0]),
            Series::new("baseline", pts(&all.baseline), Kind::Points, PALETTE[1]),
            Series::new(
                "calibrated",
                vec![(0.0, 0.0), (1.0, 1.0)],
                Kind::Line,
                PALETTE[7],
            ),
        ];
        sec.figure(
            "trust_reliability",
            &xy_chart(
                "Reliability diagram of P(|error| ≤ tolerance), out of fold",
                "predicted P [-]",
                "observed share accurate [-]",
                &series,
                300,
                false,
            )?,
            "Each point a bin of 0.1 of the predicted probability: its mean prediction against the share of its rows that were accurate; on the line when calibrated.",
        );
    }
    // Expected against real error per car.
    let parquet = dir.join("trust_validation.parquet");
    let df = read_parquet(&parquet)?;
    let err = f64_column(&df, "error_pct", &parquet)?;
    let exp = f64_column(&df, "expected_error_pct", &parquet)?;
    let test = str_column(&df, "test", &parquet)?;
    let mut tests: Vec<String> = test.clone();
    tests.sort();
    tests.dedup();
    let series: Vec<Series> = tests
        .iter()
        .enumerate()
        .map(|(k, t)| {
            let pts = (0..err.len())
                .filter(|&i| &test[i] == t && exp[i].is_finite() && err[i].is_finite())
                .map(|i| (exp[i], err[i]))
                .collect();
            Series::new(t.clone(), pts, Kind::Points, PALETTE[k % PALETTE.len()])
        })
        .collect();
    sec.figure(
        "trust_expected_vs_real",
        &xy_chart(
            "Expected error (out of fold) against the real error, per car and test",
            "expected error [%]",
            "real error [%]",
            &series,
            300,
            true,
        )
        .map_err(|e| Error::file(&parquet, e.to_string()))?,
        "Each point a car on a test: the error its statement expected, made without its make, against the error its simulation had.",
    );
    Ok(sec)
}
