//! The nightly database + validation run (`pipelines/nightly.sh`) as it is
//! scheduled: the Slurm `scrontab` entry `pipelines/slurm/nightly.scrontab`,
//! the Kubernetes CronJob `pipelines/k8s/nightly-cronjob.yaml` and the image
//! recipe `deploy/Containerfile` they run.
//!
//! Always: the scrontab file parses (one entry, a valid five-field schedule,
//! `#SCRON` lines that are sbatch options, a command that exists), the
//! CronJob runs the same schedule and command, and the manifests name the
//! paths the Containerfile installs.
//!
//! With `PTVERIFY_SLURM=1` (`.ci/run`, on the local cluster of
//! `pipelines/slurm/local-cluster.sh`): the entry's command with the entry's
//! own `#SCRON` options runs as a real Slurm batch job (`sbatch --wrap`) on a
//! tiny pipeline and must leave a complete database and a validation.
//! Debian's Slurm (22.05) has the controller's cron support but ships no
//! `scrontab` command, so the cron trigger itself is not exercised here
//! (docs/cluster.md).

use std::io::Write;
use std::path::Path;
use std::process::Command;
use std::time::{Duration, Instant};

use crate::support::BIN;

const SCRONTAB: &str = "pipelines/slurm/nightly.scrontab";
const CRONJOB: &str = "pipelines/k8s/nightly-cronjob.yaml";
const INDEXED_JOB: &str = "pipelines/k8s/database-job.yaml";
const CONTAINERFILE: &str = "deploy/Containerfile";

/// A scrontab file: the options of its entry and the entry.
struct Entry {
    options: Vec<String>,
    schedule: [String; 5],
    command: String,
}

/// Parses a scrontab file with exactly one entry (the `#SCRON` lines before
/// it are its options); panics with the line on anything else.
fn parse_scrontab(text: &str) -> Entry {
    let mut options = Vec::new();
    let mut entries = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let l = line.trim();
        if let Some(opt) = l.strip_prefix("#SCRON") {
            let opt = opt.trim();
            assert!(
                opt.starts_with("--") && opt.len() > 2 && !opt.contains(' '),
                "{SCRONTAB}:{}: a #SCRON line holds one long sbatch option, found `{opt}`",
                i + 1
            );
            options.push(opt.to_string());
        } else if l.is_empty() || l.starts_with('#') {
            continue;
        } else {
            let fields: Vec<&str> = l.splitn(6, char::is_whitespace).collect();
            assert_eq!(fields.len(), 6, "{SCRONTAB}:{}: `{l}`", i + 1);
            entries.push(Entry {
                options: std::mem::take(&mut options),
                schedule: std::array::from_fn(|k| fields[k].to_string()),
                command: fields[5].trim().to_string(),
            });
        }
    }
    assert!(
        options.is_empty(),
        "{SCRONTAB}: #SCRON lines after the last entry"
    );
    assert_eq!(entries.len(), 1, "{SCRONTAB}: one entry expected");
    entries.pop().unwrap()
}

/// A cron field: `*`, or a number or list of numbers in `lo..=hi`.
fn valid_field(f: &str, lo: u32, hi: u32) -> bool {
    f == "*"
        || f.split(',')
            .all(|n| n.parse::<u32>().is_ok_and(|n| (lo..=hi).contains(&n)))
}

fn read(path: &str) -> String {
    std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{path}: {e}"))
}

/// The value of the first `key: value` line (quotes removed).
fn yaml_value(text: &str, key: &str) -> Option<String> {
    text.lines()
        .map(str::trim)
        .find_map(|l| l.strip_prefix(&format!("{key}:")))
        .map(|v| {
            v.split(" #")
                .next()
                .unwrap()
                .trim()
                .trim_matches('"')
                .to_string()
        })
}

#[test]
fn the_scrontab_entry_and_the_cronjob_schedule_the_nightly_script() {
    let e = parse_scrontab(&read(SCRONTAB));
    let ranges = [(0, 59), (0, 23), (1, 31), (1, 12), (0, 7)];
    for (f, (lo, hi)) in e.schedule.iter().zip(ranges) {
        assert!(
            valid_field(f, lo, hi),
            "{SCRONTAB}: field `{f}` not in {lo}-{hi}"
        );
    }
    assert_eq!(e.command, "pipelines/nightly.sh");
    let script = Path::new(&e.command);
    use std::os::unix::fs::PermissionsExt;
    let mode = std::fs::metadata(script).unwrap().permissions().mode();
    assert!(mode & 0o111 != 0, "{} is not executable", e.command);
    for want in [
        "--job-name=",
        "--chdir=",
        "--cpus-per-task=",
        "--time=",
        "--output=",
    ] {
        assert!(
            e.options.iter().any(|o| o.starts_with(want)),
            "{SCRONTAB}: no {want} in {:?}",
            e.options
        );
    }

    // The CronJob: same schedule, same script, in the image's folder.
    let cron = read(CRONJOB);
    assert_eq!(yaml_value(&cron, "kind").as_deref(), Some("CronJob"));
    assert_eq!(yaml_value(&cron, "schedule"), Some(e.schedule.join(" ")));
    assert!(
        cron.contains(&format!("\"{}\"", e.command)),
        "{CRONJOB} runs another command"
    );

    // Both manifests run the image of the Containerfile: its binary, its
    // working folder, its non-root uid.
    let recipe = read(CONTAINERFILE);
    let workdir = recipe
        .lines()
        .find_map(|l| l.strip_prefix("WORKDIR /opt"))
        .map(|rest| format!("/opt{rest}"))
        .expect("a WORKDIR under /opt in the runtime stage");
    assert!(recipe.contains("COPY --from=build /out/ptverify /usr/local/bin/ptverify"));
    assert!(recipe.contains("USER 10001:10001"));
    for dir in ["data", "pipelines"] {
        assert!(
            recipe.contains(&format!("{dir} {workdir}/{dir}")),
            "{CONTAINERFILE} lacks {dir}/"
        );
    }
    for (path, text) in [(CRONJOB, &cron), (INDEXED_JOB, &read(INDEXED_JOB))] {
        assert_eq!(
            yaml_value(text, "workingDir"),
            Some(workdir.clone()),
            "{path}"
        );
        assert!(text.contains("/usr/local/bin/ptverify"), "{path}");
        assert!(
            text.contains(CONTAINERFILE),
            "{path} does not name its image recipe"
        );
        assert_eq!(
            yaml_value(text, "runAsUser").as_deref(),
            Some("10001"),
            "{path}"
        );
        assert_eq!(
            yaml_value(text, "runAsNonRoot").as_deref(),
            Some("true"),
            "{path}"
        );
    }
}

fn slurm(cmd: &str, args: &[&str]) -> std::process::Output {
    Command::new(cmd)
        .args(args)
        .output()
        .unwrap_or_else(|e| panic!("PTVERIFY_SLURM=1 but `{cmd}` cannot run: {e}"))
}

#[test]
fn the_scrontab_entry_runs_as_a_slurm_job_and_leaves_a_database_and_a_validation() {
    if std::env::var("PTVERIFY_SLURM").as_deref() != Ok("1") {
        let _ = writeln!(
            std::io::stderr(),
            "SKIPPED the_scrontab_entry_runs_as_a_slurm_job_and_leaves_a_database_and_a_validation: \
             PTVERIFY_SLURM is not 1. Start a cluster with \
             `eval \"$(pipelines/slurm/local-cluster.sh start)\"` and set PTVERIFY_SLURM=1 \
             (.ci/run does both)."
        );
        return;
    }
    let info = slurm("timeout", &["20", "sinfo", "-h", "-o", "%P %T %c"]);
    assert!(
        info.status.success(),
        "PTVERIFY_SLURM=1 but sinfo fails (is SLURM_CONF set?): {}",
        String::from_utf8_lossy(&info.stderr)
    );

    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    // A tiny pipeline with a [sweep] and a [validate] table serves as both
    // the database and the validation pipeline.
    let cycle = crate::validate::short_cycle(d);
    let fleet = crate::validate::fleet(d, &cycle);
    let p = crate::validate::pipeline(d, &fleet, &cycle, "");
    let out = d.join("nightly");

    // The entry's options, with the checkout and the log moved to here.
    let e = parse_scrontab(&read(SCRONTAB));
    let root = env!("CARGO_MANIFEST_DIR");
    let mut args: Vec<String> = vec!["--parsable".into()];
    for o in &e.options {
        if o.starts_with("--chdir=") {
            args.push(format!("--chdir={root}"));
        } else if o.starts_with("--output=") {
            args.push(format!("--output={}/slurm-%x-%j.out", d.display()));
        } else if o.starts_with("--cpus-per-task=") {
            // The CI machine may have fewer CPUs than a cluster node.
            args.push("--cpus-per-task=1".into());
        } else {
            args.push(o.clone());
        }
    }
    args.push(format!("--wrap={}", e.command));
    let submit = Command::new("sbatch")
        .args(&args)
        .env("PTVERIFY_BIN", BIN)
        .env("PTVERIFY_OUT", &out)
        .env("PTVERIFY_NIGHTLY_DATABASE", &p)
        .env("PTVERIFY_NIGHTLY_VALIDATION", &p)
        .output()
        .expect("run sbatch");
    assert!(
        submit.status.success(),
        "sbatch {args:?} failed: {}",
        String::from_utf8_lossy(&submit.stderr)
    );
    let job = String::from_utf8_lossy(&submit.stdout).trim().to_string();
    eprintln!("slurm: submitted the nightly entry as job {job}");

    let log = || {
        std::fs::read_to_string(d.join(format!("slurm-ptverify-nightly-{job}.out")))
            .unwrap_or_else(|e| format!("(no job log: {e})"))
    };
    let start = Instant::now();
    loop {
        let q = slurm("squeue", &["-h", "-j", &job, "-o", "%i %T"]);
        let text = String::from_utf8_lossy(&q.stdout).trim().to_string();
        if q.status.success() && text.is_empty() {
            break;
        }
        if start.elapsed() > Duration::from_secs(240) {
            let _ = slurm("scancel", &[&job]);
            panic!("job {job} not done after 240 s; squeue: {text}\n{}", log());
        }
        std::thread::sleep(Duration::from_millis(500));
    }
    eprintln!(
        "slurm: job {job} done in {:.1} s",
        start.elapsed().as_secs_f64()
    );

    let show = slurm("scontrol", &["-o", "show", "job", &job]);
    let text = String::from_utf8_lossy(&show.stdout);
    assert!(
        text.contains("JobState=COMPLETED") && text.contains("ExitCode=0:0"),
        "the job failed: {text}\n{}",
        log()
    );
    assert!(text.contains("JobName=ptverify-nightly"), "{text}");
    let log = log();
    assert!(log.contains("nightly: done"), "{log}");

    let m = crate::support::sweep::manifest(&out.join("database"));
    assert_eq!(m["complete"], true, "{m}");
    for f in ["validation.parquet", "validation.json"] {
        assert!(out.join("validation").join(f).is_file(), "no {f}\n{log}");
    }
}

#[test]
fn a_scrontab_file_with_a_bad_schedule_or_a_stray_option_is_refused() {
    let ok = "#SCRON --job-name=x\n0 2 * * * pipelines/nightly.sh\n";
    let e = parse_scrontab(ok);
    assert_eq!(e.options, ["--job-name=x"]);
    assert!(!valid_field("60", 0, 59));
    assert!(!valid_field("0", 1, 31));
    assert!(valid_field("1,15", 1, 31));
    for bad in [
        "#SCRON -J x\n0 2 * * * a\n",
        "0 2 * * a\n",
        "0 2 * * * a\n0 3 * * * b\n",
        "0 2 * * * a\n#SCRON --time=1\n",
    ] {
        assert!(
            std::panic::catch_unwind(|| parse_scrontab(bad)).is_err(),
            "{bad}"
        );
    }
}
