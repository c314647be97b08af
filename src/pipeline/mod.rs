//! Pipeline files (`pipelines/*.toml`): what a chain of stages runs — the
//! vehicle, the cycle and the strategy, the sweep design, the feature
//! selection, the regression, the candidates to rank and the fleet to
//! validate against (`[validate]`, see `validate::spec`). Paths are relative
//! to the pipeline file. Unknown keys are errors.
//!
//! ```toml
//! name = "thesis"
//! vehicle = "../data/vehicles/default.toml"
//! cycle = "wltc3b"
//! # strategy = "thesis"         # default: the vehicle file's
//! # procedure = "epa-ftp75"    # run's simulate stage: a test procedure instead of the cycle
//! out = "../out/thesis"         # where `ptverify run` puts the stages' outputs
//!
//! [sweep]                       # see `sweep::design`
//! design = "full-factorial"
//! [[sweep.factors]]
//! name = "bsfc_scale"
//! levels = "0.9:0.05:1.2"
//!
//! [features]                    # select-features
//! candidates = ["test_mass_kg", "ice_torque_nm", "em_torque_nm", "battery_capacity_kwh"]
//! target = "fuel_rate_gps"
//! folds = 5
//! seed = 1
//! grouped_by_run = true         # default; the thesis pipeline says false
//!
//! [fit]
//! model = "mlr"                 # default; or "willans", "forest", "best"
//! folds = 5
//! seed = 1
//! grouped_by_run = true         # default
//! clamp_at_zero = false
//! bootstrap_resamples = 200     # default; 0 = no intervals
//! bootstrap_seed = 1
//! bootstrap_level = 0.95
//!
//! [fit.forest]                  # model = "forest" (and the forest "best" compares)
//! trees = 40
//! max_depth = 10
//! min_samples_leaf = 40
//! max_rows = 20000              # training rows drawn per forest
//! bootstrap_resamples = 20      # a forest per resample: fewer than [fit]'s
//! bootstrap_trees = 8
//!
//! [rank]
//! reliable_if = "nccp >= 0.9"  # or "score >= 9" (thesis 5.7 says both)
//! [[rank.candidates]]
//! name = "simulation 1"
//! factors = { ice_torque_scale = 1.1, em_torque_scale = 1.05, mass_scale = 0.86 }
//! ```

pub mod validate_spec;

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
pub use crate::rank::spec::{FeaturesSpec, FitSpec, RankCandidate, RankSpec};
use crate::sweep::{Sweep, SweepInputs, SweepSpec};
pub use validate_spec::ValidateSpec;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipelineFile {
    pub name: String,
    pub vehicle: PathBuf,
    #[serde(default = "default_cycle")]
    pub cycle: String,
    pub strategy: Option<String>,
    /// A test procedure for `run`'s simulate stage instead of the cycle
    /// (`simulate::procedure`: epa-ftp75, epa-hwfet, epa-us06); the sweep
    /// still runs the cycle.
    pub procedure: Option<String>,
    /// Coolant temperature at the start of every simulation of the pipeline,
    /// °C (needs `[engine.thermal]` in the vehicle file); default: the vehicle
    /// file's.
    pub initial_coolant_c: Option<f64>,
    pub out: Option<PathBuf>,
    pub sweep: Option<SweepSpec>,
    #[serde(default)]
    pub features: FeaturesSpec,
    #[serde(default)]
    pub fit: FitSpec,
    #[serde(default)]
    pub rank: RankSpec,
    /// `ptverify validate`: the fleet and how its rows become variants.
    pub validate: Option<ValidateSpec>,
    /// `ptverify trust fit|validate`: the evidence and the statement's settings.
    pub trust: Option<crate::trust::TrustSpec>,
    /// `ptverify fleet`: the fleet and how its rows become vehicle files.
    pub fleet: Option<crate::fleet::FleetSpec>,
}

fn default_cycle() -> String {
    "wltc3b".to_string()
}

/// A loaded pipeline with its paths resolved against the file's folder.
#[derive(Debug, Clone)]
pub struct Pipeline {
    pub path: PathBuf,
    /// SHA-256 of the file's text.
    pub sha256: String,
    pub file: PipelineFile,
    pub vehicle_path: PathBuf,
    pub out_dir: PathBuf,
}

impl Pipeline {
    /// The factors every vehicle of the pipeline gets (`initial_coolant_c`).
    pub fn base_factors(&self) -> Vec<crate::vehicle::Factor> {
        self.file
            .initial_coolant_c
            .map(crate::vehicle::Factor::initial_coolant)
            .into_iter()
            .collect()
    }

    /// The pipeline's `procedure`, checked (an error names the file).
    /// `[trust] model`: the trust model folder the simulating stages use.
    pub fn trust_model(&self) -> Option<PathBuf> {
        self.file.trust.as_ref().and_then(|t| t.model.clone())
    }

    pub fn procedure(&self) -> Result<Option<crate::simulate::procedure::Procedure>> {
        self.file
            .procedure
            .as_deref()
            .map(|name| {
                crate::simulate::procedure::Procedure::parse(name)
                    .map_err(|e| Error::file(&self.path, format!("key `procedure`: {e}")))
            })
            .transpose()
    }

    /// The pipeline's `[sweep]`, checked against its vehicle, cycle and
    /// strategy (the runs' vehicles are built by `Sweep::validate`).
    pub fn sweep(&self) -> Result<Sweep> {
        let spec = self.file.sweep.as_ref().ok_or_else(|| {
            Error::file(
                &self.path,
                "the pipeline has no [sweep] table; see pipelines/thesis.toml for one",
            )
        })?;
        Sweep::new(&SweepInputs {
            spec,
            source: self.path.clone(),
            name: self.file.name.clone(),
            sha256: self.sha256.clone(),
            vehicle_path: self.vehicle_path.clone(),
            vehicle_as_written: self.file.vehicle.clone(),
            base_factors: self.base_factors(),
            cycle: self.file.cycle.clone(),
            strategy: self.file.strategy.clone(),
        })
    }

    pub fn load(path: &Path) -> Result<Pipeline> {
        let text = crate::io::input::read_text(path, "pipeline file")?;
        if text.trim().is_empty() {
            return Err(Error::file(
                path,
                "the pipeline file is empty; see pipelines/thesis.toml for the expected keys",
            ));
        }
        let file: PipelineFile = toml::from_str(&text)
            .map_err(|e| Error::file(path, format!("{}", e.to_string().trim_end())))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let resolve = |p: &Path| {
            if p.is_absolute() {
                p.to_path_buf()
            } else {
                base.join(p)
            }
        };
        // A cycle given as a relative file path is relative to the pipeline too.
        let mut file = file;
        if file.cycle.contains('/') || file.cycle.ends_with(".csv") {
            file.cycle = resolve(Path::new(&file.cycle)).display().to_string();
        }
        crate::rank::check_model("[fit] model", &file.fit.model)
            .and_then(|_| file.fit.forest.check("[fit.forest]"))
            .map_err(|e| Error::file(path, e.to_string()))?;
        if let Some(t) = file.trust.as_mut() {
            t.evidence = t.evidence.iter().map(|e| resolve(e.as_path())).collect();
            t.model = t.model.as_deref().map(resolve);
        }
        let vehicle_path = resolve(&file.vehicle);
        let out_dir = match &file.out {
            Some(o) => resolve(o),
            None => PathBuf::from("out").join(&file.name),
        };
        Ok(Pipeline {
            path: path.to_path_buf(),
            sha256: crate::io::hash::sha256_hex(text.as_bytes()),
            file,
            vehicle_path,
            out_dir,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sweep::Design;
    use crate::vehicle::SCALE_FACTORS;

    #[test]
    fn a_pipeline_names_its_procedure() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("p.toml");
        let with = |line: &str| {
            std::fs::write(
                &path,
                format!("name = \"p\"\nvehicle = \"v.toml\"\n{line}\n"),
            )
            .unwrap();
            Pipeline::load(&path).unwrap()
        };
        assert_eq!(with("").procedure().unwrap(), None);
        assert_eq!(
            with("procedure = \"epa-hwfet\"").procedure().unwrap(),
            Some(crate::simulate::procedure::Procedure::EpaHwfet)
        );
        let e = with("procedure = \"hwfet\"")
            .procedure()
            .unwrap_err()
            .to_string();
        assert!(e.contains("p.toml") && e.contains("epa-hwfet"), "{e}");
    }

    #[test]
    fn the_thesis_pipeline_reproduces_table_5_1() {
        let p = Pipeline::load(Path::new("pipelines/thesis.toml")).unwrap();
        assert_eq!(
            p.vehicle_path,
            Path::new("pipelines/../data/vehicles/default.toml")
        );
        assert_eq!(p.out_dir, Path::new("pipelines/../out/thesis"));
        let design = Design::new(p.file.sweep.as_ref().unwrap(), SCALE_FACTORS).unwrap();
        assert_eq!(design.n_runs(), 875);
        assert_eq!(
            design.factor_names(),
            vec![
                "bsfc_scale",
                "mass_scale",
                "ice_torque_scale",
                "em_torque_scale"
            ]
        );
        assert_eq!(p.file.rank.candidates.len(), 3);
        assert_eq!(p.file.rank.candidates[1].factors["ice_torque_scale"], 1.5);
        assert_eq!(p.file.features.folds, 5);
        // Thesis-literal: row folds, though run folds are the default.
        assert!(!p.file.features.grouped_by_run && !p.file.fit.grouped_by_run);
        assert!(FeaturesSpec::default().grouped_by_run && FitSpec::default().grouped_by_run);
    }

    #[test]
    fn unknown_pipeline_keys_are_errors() {
        let dir = tempfile::tempdir().unwrap();
        let f = dir.path().join("p.toml");
        std::fs::write(&f, "name = \"x\"\nvehicle = \"v.toml\"\ncycel = \"udds\"\n").unwrap();
        let e = Pipeline::load(&f).unwrap_err().to_string();
        assert!(
            e.contains("unknown field `cycel`") && e.contains("p.toml"),
            "{e}"
        );
    }
}
