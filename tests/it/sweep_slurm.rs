//! The sweep as a real Slurm array job (`sbatch --array`), on the local
//! single-node cluster of `pipelines/slurm/local-cluster.sh`: its database
//! must equal the single-process one.
//!
//! Runs when `PTVERIFY_SLURM=1` (`.ci/run` sets it after starting the
//! cluster, with `SLURM_CONF` pointing at it) and then fails if Slurm does
//! not work; without the variable it says it is skipped. By hand:
//!
//! ```sh
//! eval "$(pipelines/slurm/local-cluster.sh start)"
//! PTVERIFY_SLURM=1 cargo test --release --test it sweep_slurm -- --nocapture
//! ```

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::sweep::*;

const DESIGN: &str = r#"design = "latin-hypercube"
runs = 40
seed = 11
[sweep.factors]
mass_scale = "0.8:0.1:1.2"
ice_torque_scale = [0.8, 1.2]
bsfc_scale = [0.9, 1.2]
"#;

fn slurm(cmd: &str, args: &[&str]) -> std::process::Output {
    Command::new(cmd)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("PTVERIFY_SLURM=1 but `{cmd}` cannot run: {e}"))
}

fn logs(dir: &Path) -> String {
    let mut text = String::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("slurm-")
        {
            text += &format!(
                "--- {}\n{}\n",
                p.display(),
                std::fs::read_to_string(&p).unwrap_or_default()
            );
        }
    }
    text
}

#[test]
fn slurm_array_job_builds_the_single_process_database() {
    if std::env::var("PTVERIFY_SLURM").as_deref() != Ok("1") {
        // Straight to the stream, not through the test harness's capture, so
        // the skip shows in every `cargo test` run.
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED slurm_array_job_builds_the_single_process_database: PTVERIFY_SLURM is not 1. \
             Start a cluster with `eval \"$(pipelines/slurm/local-cluster.sh start)\"` and set \
             PTVERIFY_SLURM=1 (.ci/run does both)."
        );
        return;
    }
    // (sinfo retries for a minute when it finds no controller: cut it short.)
    let info = slurm("timeout", &["20", "sinfo", "-h", "-o", "%P %T %c"]);
    assert!(
        info.status.success(),
        "PTVERIFY_SLURM=1 but sinfo fails (is SLURM_CONF set?): {}",
        String::from_utf8_lossy(&info.stderr)
    );
    eprintln!("slurm: {}", String::from_utf8_lossy(&info.stdout).trim());

    let dir = tempfile::tempdir().unwrap();
    let p = pipeline(dir.path(), "slurm", "hwfet", DESIGN);
    let reference = dir.path().join("reference");
    sweep(&p, &reference, &[]);

    let out = dir.path().join("database");
    let root = env!("CARGO_MANIFEST_DIR");
    let script = format!("{root}/pipelines/slurm/database.sbatch");
    let submit = Command::new("sbatch")
        .args([
            "--parsable",
            "--array=0-3",
            "--cpus-per-task=1",
            "--job-name=ptverify-test",
            &format!("--chdir={root}"),
            &format!("--output={}/slurm-%A_%a.out", dir.path().display()),
            &script,
            p.to_str().unwrap(),
            out.to_str().unwrap(),
        ])
        .env("PTVERIFY_BIN", BIN)
        .env_remove("PTVERIFY_TEST_PAUSE_AFTER_RUNS")
        .output()
        .expect("run sbatch");
    assert!(
        submit.status.success(),
        "sbatch failed: {}",
        String::from_utf8_lossy(&submit.stderr)
    );
    let job = String::from_utf8_lossy(&submit.stdout)
        .trim()
        .split(';')
        .next()
        .unwrap()
        .to_string();
    eprintln!("slurm: submitted array job {job}");

    // Wait (bounded) until no task of the job is pending or running.
    let start = Instant::now();
    loop {
        let q = slurm("squeue", &["-h", "-j", &job, "-o", "%i %T"]);
        let text = String::from_utf8_lossy(&q.stdout).trim().to_string();
        if q.status.success() && text.is_empty() {
            break;
        }
        if start.elapsed() > Duration::from_secs(240) {
            let _ = slurm("scancel", &[&job]);
            panic!(
                "array job {job} not done after 240 s; squeue: {text}\n{}",
                logs(dir.path())
            );
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    eprintln!(
        "slurm: job {job} done in {:.1} s",
        start.elapsed().as_secs_f64()
    );

    // Every task completed with exit code 0.
    let show = slurm("scontrol", &["-o", "show", "job", &job]);
    let text = String::from_utf8_lossy(&show.stdout);
    let tasks: Vec<&str> = text
        .lines()
        .filter(|l| l.contains("ArrayTaskId="))
        .collect();
    assert_eq!(tasks.len(), 4, "{text}\n{}", logs(dir.path()));
    for t in &tasks {
        assert!(
            t.contains("JobState=COMPLETED") && t.contains("ExitCode=0:0"),
            "a task failed: {t}\n{}",
            logs(dir.path())
        );
    }
    let log = logs(dir.path());
    for k in 0..4 {
        assert!(log.contains(&format!("task {k} of 4")), "{log}");
    }

    // The same database as one process wrote.
    let names: Vec<String> = parts(&out)
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect();
    assert_eq!(
        names,
        (0..4)
            .map(|k| format!("part-{k:05}-of-00004.parquet"))
            .collect::<Vec<_>>()
    );
    let m = manifest(&out);
    assert_eq!(m["complete"], true, "{m}");
    assert_eq!(m["shards_done"], serde_json::json!([0, 1, 2, 3]));
    assert_eq!(database_rows(&out), database_rows(&reference));
    assert_eq!(
        std::fs::read(out.join("runs.parquet")).unwrap(),
        std::fs::read(reference.join("runs.parquet")).unwrap()
    );
    assert_eq!(m["config_hash"], manifest(&reference)["config_hash"]);
}
