//! Drive cycles: speed over time, and the quasi-static discretisation.
//!
//! A cycle is given by name (the legislated cycles shipped in `data/cycles`,
//! compiled into the binary) or by a CSV file with the columns
//! `time_s,speed_kmh[,grade_pct]`. Samples `(t_i, v_i)` give steps
//! `i = 1..N-1` of length `h = t_i - t_{i-1}` with the mean speed
//! `(v_i + v_{i-1}) / 2` and acceleration `(v_i - v_{i-1}) / h` (thesis eq. 2.1,
//! 2.2); the step is labelled with its end time `t_i`.

use std::path::Path;

use crate::error::{Error, Result};
use crate::io::csv_table::NumericTable;
use crate::io::hash::sha256_hex;
use crate::units::KMH_PER_MPS;

/// The cycles shipped with ptverify: `(name, file, CSV text)`.
pub const BUILTIN_CYCLES: &[(&str, &str, &str)] = &[
    (
        "wltc1",
        "data/cycles/wltc1.csv",
        include_str!("../data/cycles/wltc1.csv"),
    ),
    (
        "wltc2",
        "data/cycles/wltc2.csv",
        include_str!("../data/cycles/wltc2.csv"),
    ),
    (
        "wltc3a",
        "data/cycles/wltc3a.csv",
        include_str!("../data/cycles/wltc3a.csv"),
    ),
    (
        "wltc3b",
        "data/cycles/wltc3b.csv",
        include_str!("../data/cycles/wltc3b.csv"),
    ),
    (
        "nedc",
        "data/cycles/nedc.csv",
        include_str!("../data/cycles/nedc.csv"),
    ),
    (
        "udds",
        "data/cycles/udds.csv",
        include_str!("../data/cycles/udds.csv"),
    ),
    (
        "ftp75",
        "data/cycles/ftp75.csv",
        include_str!("../data/cycles/ftp75.csv"),
    ),
    (
        "hwfet",
        "data/cycles/hwfet.csv",
        include_str!("../data/cycles/hwfet.csv"),
    ),
    (
        "us06",
        "data/cycles/us06.csv",
        include_str!("../data/cycles/us06.csv"),
    ),
];

#[derive(Debug, Clone)]
pub struct Cycle {
    /// Name given on the command line (or the file stem of a CSV).
    pub name: String,
    /// Where it came from: a path, or `builtin:NAME`.
    pub source: String,
    /// SHA-256 of the CSV text.
    pub sha256: String,
    pub time_s: Vec<f64>,
    pub speed_mps: Vec<f64>,
    /// Road grade per sample, rad.
    pub grade_rad: Vec<f64>,
}

/// One quasi-static step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Step {
    /// End time of the step, s.
    pub t_s: f64,
    pub h_s: f64,
    pub speed_mps: f64,
    pub accel_mps2: f64,
    pub grade_rad: f64,
    /// Both samples at zero speed.
    pub standstill: bool,
}

impl Cycle {
    /// A shipped cycle by name, or a CSV file by path.
    pub fn load(name_or_path: &str) -> Result<Cycle> {
        if let Some((name, _, text)) = BUILTIN_CYCLES.iter().find(|(n, _, _)| *n == name_or_path) {
            return Cycle::parse(
                text,
                Path::new(&format!("builtin cycle `{name}`")),
                name,
                format!("builtin:{name}"),
            );
        }
        let path = Path::new(name_or_path);
        let looks_like_path =
            name_or_path.contains('/') || name_or_path.contains('.') || path.exists();
        if !looks_like_path {
            let names: Vec<&str> = BUILTIN_CYCLES.iter().map(|c| c.0).collect();
            return Err(Error::invalid(
                format!("cycle `{name_or_path}`"),
                format!("unknown cycle name; expected one of {} or a CSV file with columns time_s,speed_kmh[,grade_pct]", names.join(", ")),
            ));
        }
        let text = crate::io::input::read_text(path, "cycle file")?;
        let name = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| name_or_path.to_string());
        Cycle::parse(&text, path, &name, path.display().to_string())
    }

    /// Parses cycle CSV text; `path` labels error messages.
    pub fn parse(text: &str, path: &Path, name: &str, source: String) -> Result<Cycle> {
        let table = NumericTable::parse(text, path, &["time_s", "speed_kmh"], &["grade_pct"])?;
        Cycle::from_table(&table, text, name, source)
    }

    fn from_table(table: &NumericTable, text: &str, name: &str, source: String) -> Result<Cycle> {
        let path = &table.path;
        let t = table.column("time_s");
        let v = table.column("speed_kmh");
        if t.len() < 2 {
            return Err(Error::file(path, "a cycle needs at least 2 samples"));
        }
        for i in 1..t.len() {
            if !(t[i] > t[i - 1]) {
                return Err(Error::line(
                    path,
                    NumericTable::line_of(i),
                    format!(
                        "column `time_s`: time must increase strictly, but {} follows {}",
                        t[i],
                        t[i - 1]
                    ),
                ));
            }
        }
        if let Some(i) = v.iter().position(|&x| x < 0.0) {
            return Err(Error::line(
                path,
                NumericTable::line_of(i),
                format!("column `speed_kmh`: negative speed {}", v[i]),
            ));
        }
        table.check_ranges()?;
        // The step between two samples (io::ranges `cycle.step_s`): a step of
        // a nanosecond makes the difference acceleration meaningless.
        let step = crate::io::ranges::find("cycle.step_s").expect("in the table");
        let mut warned = false;
        for i in 1..t.len() {
            let h = t[i] - t[i - 1];
            match step.judge(h) {
                crate::io::ranges::Verdict::Ok => {}
                crate::io::ranges::Verdict::Implausible(m) => {
                    if !warned {
                        crate::io::ranges::warn(format!(
                            "{}:{}: the step from {} s: {m}",
                            path.display(),
                            NumericTable::line_of(i),
                            t[i - 1]
                        ));
                        warned = true;
                    }
                }
                crate::io::ranges::Verdict::Refused(m) => {
                    return Err(Error::line(
                        path,
                        NumericTable::line_of(i),
                        format!(
                            "column `time_s`: the step from {} s to {} s: {m}",
                            crate::io::ranges::show(t[i - 1]),
                            crate::io::ranges::show(t[i])
                        ),
                    ))
                }
            }
        }
        if let Some(i) = v.iter().position(|&x| x < 0.0) {
            return Err(Error::line(
                path,
                NumericTable::line_of(i),
                format!("column `speed_kmh`: negative speed {}", v[i]),
            ));
        }
        let grade_rad = match table.get("grade_pct") {
            Some(g) => {
                if let Some(i) = g.iter().position(|x| x.abs() > 100.0) {
                    return Err(Error::line(
                        path,
                        NumericTable::line_of(i),
                        format!("column `grade_pct`: {} % is beyond +-100 %", g[i]),
                    ));
                }
                g.iter().map(|p| (p / 100.0).atan()).collect()
            }
            None => vec![0.0; t.len()],
        };
        Ok(Cycle {
            name: name.to_string(),
            source,
            sha256: sha256_hex(text.as_bytes()),
            time_s: t.to_vec(),
            speed_mps: v.iter().map(|x| x / KMH_PER_MPS).collect(),
            grade_rad,
        })
    }

    /// A cycle from arrays (e.g. a measured speed trace); checked like a file.
    pub fn from_samples(
        name: &str,
        source: &str,
        time_s: Vec<f64>,
        speed_mps: Vec<f64>,
    ) -> Result<Cycle> {
        let mut text = String::from("time_s,speed_kmh\n");
        for (t, v) in time_s.iter().zip(&speed_mps) {
            text.push_str(&format!("{t},{}\n", v * KMH_PER_MPS));
        }
        let mut c = Cycle::parse(&text, Path::new(source), name, source.to_string())?;
        c.speed_mps = speed_mps.iter().map(|v| v.max(0.0)).collect();
        Ok(c)
    }

    pub fn n_steps(&self) -> usize {
        self.time_s.len() - 1
    }

    pub fn steps(&self) -> impl Iterator<Item = Step> + '_ {
        (1..self.time_s.len()).map(move |i| {
            let h = self.time_s[i] - self.time_s[i - 1];
            let (v0, v1) = (self.speed_mps[i - 1], self.speed_mps[i]);
            Step {
                t_s: self.time_s[i],
                h_s: h,
                speed_mps: 0.5 * (v0 + v1),
                accel_mps2: (v1 - v0) / h,
                grade_rad: 0.5 * (self.grade_rad[i - 1] + self.grade_rad[i]),
                standstill: v0 == 0.0 && v1 == 0.0,
            }
        })
    }

    pub fn duration_s(&self) -> f64 {
        self.time_s[self.time_s.len() - 1] - self.time_s[0]
    }

    /// Distance by the trapezoidal rule (= the sum of step mean speeds x h), km.
    pub fn distance_km(&self) -> f64 {
        self.steps().map(|s| s.speed_mps * s.h_s).sum::<f64>() / 1000.0
    }

    pub fn max_speed_kmh(&self) -> f64 {
        self.speed_mps.iter().cloned().fold(0.0, f64::max) * KMH_PER_MPS
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_use_mean_speed_and_difference_acceleration() {
        let c = Cycle::parse(
            "time_s,speed_kmh\n0,0\n1,3.6\n3,10.8\n",
            Path::new("c.csv"),
            "c",
            "c.csv".into(),
        )
        .unwrap();
        let s: Vec<Step> = c.steps().collect();
        assert_eq!(s.len(), 2);
        assert_eq!(
            (s[0].t_s, s[0].h_s, s[0].speed_mps, s[0].accel_mps2),
            (1.0, 1.0, 0.5, 1.0)
        );
        assert_eq!(
            (s[1].t_s, s[1].h_s, s[1].speed_mps, s[1].accel_mps2),
            (3.0, 2.0, 2.0, 1.0)
        );
        assert!((c.distance_km() - 0.0045).abs() < 1e-15);
    }

    #[test]
    fn grade_is_read_in_percent_and_stored_in_radians() {
        let c = Cycle::parse(
            "time_s,speed_kmh,grade_pct\n0,0,10\n1,1,10\n",
            Path::new("c.csv"),
            "c",
            "c".into(),
        )
        .unwrap();
        assert!((c.grade_rad[0] - 0.1f64.atan()).abs() < 1e-15);
    }

    #[test]
    fn bad_cycles_are_rejected_with_the_line() {
        let p = Path::new("bad.csv");
        let e = Cycle::parse("time_s,speed_kmh\n0,0\n2,1\n1,2\n", p, "b", "b".into()).unwrap_err();
        assert_eq!(
            e.to_string(),
            "bad.csv:4: column `time_s`: time must increase strictly, but 1 follows 2"
        );
        let e = Cycle::parse("time_s,speed_kmh\n0,0\n1,-1\n", p, "b", "b".into()).unwrap_err();
        assert!(e.to_string().starts_with("bad.csv:3:"), "{e}");
        let e = Cycle::parse("time,speed\n0,0\n", p, "b", "b".into()).unwrap_err();
        assert!(e.to_string().contains("missing column `time_s`"), "{e}");
        let e = Cycle::load("wltc4").unwrap_err();
        assert!(e.to_string().contains("unknown cycle name"), "{e}");
    }
}
