//! The fleet stage (`ptverify fleet`): every usable row of the pipeline's
//! `[fleet]` table as a vehicle file, run through its tests (see
//! `crate::fleet`), into `DIR/vehicles/<id>.toml`, `DIR/fleet.parquet` and
//! `DIR/fleet.json`.
//!
//! The plan groups the rows and writes each vehicle's file text (no
//! simulation), so every output is named before the run: the vehicle files
//! (those the vehicle loader then refuses too, so the refusal can be read
//! in the file fleet.json names), the table and the record, all published
//! together by [`super::execute`]. After a publish, vehicle files of an
//! earlier run that this one did not write are removed.

use std::path::{Path, PathBuf};

use super::{execute, Fingerprint, Plan, Scope, Stage, Staging};
use crate::error::{Error, Result};
use crate::fleet::output::{write_table_file, FleetFile};
use crate::fleet::{self, FleetRun, Inputs, Preparation};
use crate::io::versioned::VersionedFile;
use crate::pipeline::Pipeline;

/// What the stage is asked to do.
#[derive(Debug, Clone)]
pub struct Options {
    pub pipeline: PathBuf,
    /// Default: the pipeline's `out`.
    pub out: Option<PathBuf>,
    /// Simulation threads (default: every core).
    pub jobs: Option<usize>,
    pub force: bool,
}

/// What a run produced.
#[derive(Debug, Clone)]
pub struct Ran {
    pub run: Box<FleetRun>,
    pub file: Box<FleetFile>,
}

/// What the stage did.
pub type Outcome = super::Outcome<Ran>;

/// `DIR/technologies.toml`: the grouped fit's constants.
pub fn technologies_path(out: &Path) -> PathBuf {
    out.join("technologies.toml")
}

/// `DIR/fleet.parquet`, `DIR/fleet.json`, `DIR/vehicles`.
pub fn outputs(out: &Path) -> (PathBuf, PathBuf, PathBuf) {
    (
        out.join("fleet.parquet"),
        out.join("fleet.json"),
        out.join("vehicles"),
    )
}

/// Checks the inputs, and (unless up to date) runs the fleet and publishes
/// its files; `note` gets a line per step, `progress(done, total)` one call
/// per vehicle. Returns the output folder with the outcome.
pub fn run(
    args: &Options,
    note: &dyn Fn(&str),
    progress: &(dyn Fn(u64, u64) + Sync),
) -> Result<(PathBuf, Outcome)> {
    let p = Pipeline::load(&args.pipeline)?;
    let spec = p.file.fleet.clone().ok_or_else(|| {
        Error::file(
            &p.path,
            "the pipeline has no [fleet] table; see pipelines/epa_fleet.toml for one",
        )
    })?;
    let out = args.out.clone().unwrap_or_else(|| p.out_dir.clone());
    let jobs = super::jobs(args.jobs)?;
    let stage = Fleet {
        args,
        pipeline: p,
        spec,
        out: out.clone(),
        jobs,
        note,
        progress,
    };
    let outcome = execute(&stage, args.force)?;
    if let Outcome::Ran(r) = &outcome {
        remove_stale_vehicle_files(&out, &r.run)?;
    }
    Ok((out, outcome))
}

struct Fleet<'a> {
    args: &'a Options,
    pipeline: Pipeline,
    spec: fleet::FleetSpec,
    out: PathBuf,
    jobs: usize,
    note: &'a dyn Fn(&str),
    progress: &'a (dyn Fn(u64, u64) + Sync),
}

impl Stage for Fleet<'_> {
    type Prepared = (Inputs, Preparation, String);
    type Ran = Ran;

    /// Everything the result depends on, checked before any simulation;
    /// the vehicles' files written (in memory) to name them as outputs.
    fn plan(&self) -> Result<(Plan, Self::Prepared)> {
        let p = &self.pipeline;
        let inputs = fleet::load(&self.spec, &p.path, p.file.strategy.clone())?;
        let mut fp = Fingerprint::new("fleet")
            .part("pipeline", &p.sha256)
            .part("fleet", &inputs.fleet_sha256)
            .part("strategy", p.file.strategy.clone().unwrap_or_default());
        for t in &inputs.templates {
            fp = fp.part(&format!("template:{}", t.label), &t.input_hash);
        }
        for t in &inputs.tables {
            fp = fp.file(&format!("table:{}", t.display()), t)?;
        }
        for pr in &inputs.procedures {
            fp = fp.part(&format!("procedure:{}", pr.name), pr.fingerprint());
        }
        let hash = fp.hex();
        let prep = fleet::prepare(&inputs)?;
        let (table_path, json_path, vehicles_dir) = outputs(&self.out);
        let mut outs: Vec<PathBuf> = prep
            .vehicles
            .iter()
            .map(|v| vehicles_dir.join(&v.file_name))
            .collect();
        outs.push(table_path);
        if self.spec.fit.is_some() {
            outs.push(technologies_path(&self.out));
        }
        outs.push(json_path.clone());
        let plan = Plan {
            stage: "fleet",
            fingerprint: hash.clone(),
            outputs: outs,
            record: json_path,
            scope: Scope::Record,
        };
        Ok((plan, (inputs, prep, hash)))
    }

    fn run(&self, (inputs, prep, hash): Self::Prepared, staged: &Staging) -> Result<Ran> {
        (self.note)(&format!(
            "{} vehicles from {} rows of {} ({} refused before simulation)",
            prep.vehicles.len() + prep.refused.len(),
            prep.rows_used,
            inputs.table.path.display(),
            prep.refused.len()
        ));
        let (table_path, json_path, vehicles_dir) = outputs(&self.out);
        let run = fleet::run(
            &inputs,
            prep,
            &fleet::Options {
                vehicles_dir: vehicles_dir.clone(),
                jobs: self.jobs,
            },
            self.progress,
            self.note,
        )?;
        crate::io::atomic::ensure_dir(&vehicles_dir)?;
        for (name, text) in &run.files {
            crate::io::atomic::write_bytes(
                &staged.path(&vehicles_dir.join(name)),
                text.as_bytes(),
            )?;
        }
        write_table_file(&staged.path(&table_path), &run, &hash)?;
        let file = FleetFile::of(&run, &hash, &self.args.pipeline);
        if let Some(s) = &file.fit {
            let text = crate::fleet::fit_output::technologies_toml(
                &run,
                s,
                &self.args.pipeline.display().to_string(),
                &hash,
            );
            crate::io::atomic::write_bytes(
                &staged.path(&technologies_path(&self.out)),
                text.as_bytes(),
            )?;
        }
        file.write(&staged.path(&json_path))?;
        Ok(Ran {
            run: Box::new(run),
            file: Box::new(file),
        })
    }
}

/// Removes the `.toml` files of `DIR/vehicles` that `run` did not write (an
/// earlier run's vehicles that are no longer in the fleet).
fn remove_stale_vehicle_files(out: &Path, run: &FleetRun) -> Result<()> {
    let (_, _, dir) = outputs(out);
    let keep: std::collections::HashSet<&str> = run.files.iter().map(|(n, _)| n.as_str()).collect();
    let entries =
        std::fs::read_dir(&dir).map_err(|e| Error::io(format!("reading {}", dir.display()), e))?;
    for e in entries.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.ends_with(".toml") && !keep.contains(name.as_str()) {
            std::fs::remove_file(e.path())
                .map_err(|err| Error::io(format!("removing {}", e.path().display()), err))?;
        }
    }
    Ok(())
}
