//! `talus validate`: runs the cases of a suite on a talus engine, reads the
//! stored LIGGGHTS and YADE references of the same setups, computes every
//! metric of `reference/thresholds.toml` for all three with one code, and
//! gives a verdict per metric (DESIGN.md's comparison rule).
//!
//! This file holds what a validation run decides (`Summary`, one
//! `MetricResult` per metric) and its options; `run` runs the cases,
//! `prepare` checks each case's set-up first, `judge` gives the verdicts.

pub mod case_metrics;
pub mod contact;
pub mod curves;
pub mod history;
mod judge;
pub mod perturbation;
mod prepare;
mod run;
pub mod sensitivity;
pub mod statistics;
pub mod suggest;
pub mod thresholds;

use std::path::PathBuf;

use serde::{Deserialize, Serialize};

use crate::record::RunRecord;
use crate::scenario::Scenario;
use case_metrics::Metric;
pub use perturbation::Perturbation;
pub use run::validate;
use statistics::EnsembleTest;
use thresholds::CaseThresholds;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Suite {
    /// The impacts, energy conservation, the cooling gas and the small
    /// pour: minutes on lavapipe.
    Ci,
    /// Every stored case, packing-poly and hopper-poly included.
    Full,
    /// The contact-level benchmarks of Chung & Ooi (2011) and MFiX-DEM's
    /// verification cases, against theory, the paper's curves and stored
    /// LIGGGHTS and YADE runs of the same impacts (validate::contact).
    Contact,
}

impl Suite {
    pub fn cases(self) -> &'static [&'static str] {
        match self {
            Suite::Ci => &[
                "collision-pair",
                "collision-pair-elastic",
                "energy-elastic",
                "gas-cooling",
                "packing-small",
            ],
            Suite::Full => &[
                "collision-pair",
                "collision-pair-elastic",
                "energy-elastic",
                "gas-cooling",
                "packing-small",
                "packing-poly",
                "hopper-poly",
            ],
            Suite::Contact => &[],
        }
    }
}

/// Which talus engine runs the cases.
#[derive(Debug, Clone, Copy)]
pub enum EngineSetup {
    Cpu {
        threads: usize,
    },
    /// A new context is made for each case (`GpuContext::new`).
    Gpu,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Verdict {
    Pass,
    Fail,
}

/// One row of the table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MetricResult {
    pub case: String,
    pub metric: String,
    pub unit: String,
    pub talus: Option<f64>,
    pub yade: Option<f64>,
    pub liggghts: Option<f64>,
    /// |YADE − LIGGGHTS|.
    pub spread: Option<f64>,
    pub tolerance: Option<f64>,
    pub theory: Option<(f64, f64)>,
    pub verdict: Verdict,
    /// Why it failed, or what could not be computed.
    pub note: String,
    /// An ensemble case's statistics (talus, yade and liggghts above are
    /// then the means of their realizations).
    #[serde(default)]
    pub ensemble: Option<EnsembleTest>,
    /// An ensemble case's value in each realization, per code.
    #[serde(default)]
    pub realizations: Option<RealizationValues>,
}

impl MetricResult {
    /// A row that fails until a judge passes it, with no values yet.
    fn failed(case: &str, metric: Metric, theory: Option<(f64, f64)>) -> MetricResult {
        MetricResult {
            case: case.to_string(),
            metric: metric.name().to_string(),
            unit: metric.unit().to_string(),
            talus: None,
            yade: None,
            liggghts: None,
            spread: None,
            tolerance: None,
            theory,
            verdict: Verdict::Fail,
            note: String::new(),
            ensemble: None,
            realizations: None,
        }
    }
}

/// One metric's value in each realization of an ensemble case.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RealizationValues {
    pub talus: Vec<f64>,
    pub yade: Vec<f64>,
    pub liggghts: Vec<f64>,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseSummary {
    pub case: String,
    pub scenario: String,
    /// All of talus's realizations together.
    pub wall_time_s: f64,
    pub perturbed: Option<Perturbation>,
    /// Talus's realizations (the first is `first_realization`) and the
    /// references' per code.
    #[serde(default = "one")]
    pub talus_realizations: u32,
    #[serde(default)]
    pub first_realization: u32,
    #[serde(default = "one")]
    pub reference_realizations: u32,
}

fn one() -> u32 {
    1
}

/// Everything a validation run decided (summary.json).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub date: String,
    pub commit: String,
    /// Host, CPU model and cores of the run.
    #[serde(default)]
    pub machine: String,
    pub engine: String,
    pub device: String,
    pub cases: Vec<CaseSummary>,
    pub results: Vec<MetricResult>,
    pub wall_time_s: f64,
    /// The stored references compared with, and how they were found.
    #[serde(default)]
    pub references: String,
    /// The stated chance that a correct engine fails this run's ensemble
    /// metrics, and each one's share (α/M).
    #[serde(default)]
    pub false_alarm_rate: f64,
    #[serde(default)]
    pub alpha_per_metric: f64,
    /// The suite, where it is not made of stored cases (the contact
    /// suite: its cases have no scenario file to re-read).
    #[serde(default)]
    pub suite: Option<Suite>,
    /// The contact suite's curves (talus under each law, and the paper).
    #[serde(default)]
    pub figures: Vec<contact::Figure>,
}

impl Summary {
    pub fn passed(&self) -> bool {
        self.results.iter().all(|r| r.verdict == Verdict::Pass)
    }
}

/// One case's three runs, for the report.
pub struct CaseRuns {
    pub case: String,
    pub scenario: Scenario,
    pub thresholds: CaseThresholds,
    /// (engine name, record): talus first, then LIGGGHTS and YADE; of an
    /// ensemble, each code's first realization.
    pub records: Vec<(String, RunRecord)>,
    /// An ensemble case's curves as mean and band, per engine with two
    /// realizations or more.
    pub bands: Vec<curves::Band>,
}

pub struct Options {
    pub reference_dir: PathBuf,
    /// How the reference folder was found (`--references`, ...), for the
    /// summary.
    pub found_by: &'static str,
    pub cases: Vec<String>,
    pub engine: EngineSetup,
    pub perturbation: Option<Perturbation>,
    /// Talus realizations per ensemble case (default: as many as the case
    /// stores per code).
    pub realizations: Option<u32>,
    /// Talus's first realization of an ensemble case: S gives clouds
    /// S..S+K−1, independent of the references' 0..K−1 when S >= K.
    pub realization_offset: u32,
}

impl Options {
    /// The same set-up (folder, cases, engine, realizations), for another
    /// run.
    pub fn clone_setup(&self) -> Options {
        Options {
            reference_dir: self.reference_dir.clone(),
            found_by: self.found_by,
            cases: self.cases.clone(),
            engine: self.engine,
            perturbation: self.perturbation,
            realizations: self.realizations,
            realization_offset: self.realization_offset,
        }
    }
}
