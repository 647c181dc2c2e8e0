//! `talus validate`: runs the cases of a suite on a talus engine, reads the
//! stored LIGGGHTS and YADE references of the same setups, computes every
//! metric of `reference/thresholds.toml` for all three with one code, and
//! gives a verdict per metric (DESIGN.md's comparison rule).

pub mod case_metrics;
pub mod history;
pub mod thresholds;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::engine::cpu::CpuEngine;
use crate::engine::driver::{self, RunRecord};
use crate::engine::gpu::context::GpuContext;
use crate::engine::gpu::GpuEngine;
use crate::engine::Engine;
use crate::error::{Error, InputError, Result};
use crate::metrics::bed::SamplingBox;
use crate::refcodes::reference;
use crate::refcodes::Code;
use crate::scenario::{LoadOptions, Scenario};
use case_metrics::{Evaluated, Metric};
use thresholds::{CaseThresholds, Rule, Thresholds};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Suite {
    /// The impacts, energy conservation and the small pour: minutes on
    /// lavapipe.
    Ci,
    /// Every stored case, packing-poly and hopper-poly included.
    Full,
}

impl Suite {
    pub fn cases(self) -> &'static [&'static str] {
        match self {
            Suite::Ci => &[
                "collision-pair",
                "collision-pair-elastic",
                "energy-elastic",
                "packing-small",
            ],
            Suite::Full => &[
                "collision-pair",
                "collision-pair-elastic",
                "energy-elastic",
                "packing-small",
                "packing-poly",
                "hopper-poly",
            ],
        }
    }
}

/// A deliberate fault in talus's run (never in the references), to show
/// that the gate fails: the material's friction or restitution replaced.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum Perturbation {
    Friction(f64),
    Restitution(f64),
}

impl std::str::FromStr for Perturbation {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (key, value) = s
            .split_once('=')
            .ok_or("not KEY=VALUE (fix: write e.g. friction=0.1)")?;
        let v: f64 = value
            .parse()
            .map_err(|_| format!("`{value}` is not a number (fix: write e.g. friction=0.1)"))?;
        match key {
            "friction" if v.is_finite() && v >= 0.0 => Ok(Perturbation::Friction(v)),
            "friction" => Err(format!(
                "friction {value} is not a coefficient >= 0 (fix: give e.g. friction=0.1)"
            )),
            // The scenario's own rule (scenario::Validator::material).
            "restitution" if v > 0.05 && v <= 1.0 => Ok(Perturbation::Restitution(v)),
            "restitution" => Err(format!(
                "restitution {value} is outside (0.05, 1] (fix: give e.g. restitution=0.9)"
            )),
            _ => Err(format!(
                "unknown key `{key}` (fix: use friction or restitution)"
            )),
        }
    }
}

impl Perturbation {
    fn apply(&self, scenario: &mut Scenario) {
        let materials = std::iter::once(&mut scenario.particle_material)
            .chain(scenario.walls.iter_mut().map(|w| &mut w.material));
        for m in materials {
            match *self {
                Perturbation::Friction(v) => m.friction = v,
                Perturbation::Restitution(v) => m.restitution = v,
            }
        }
    }
}

/// Which talus engine runs the cases.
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
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct CaseSummary {
    pub case: String,
    pub scenario: String,
    pub wall_time_s: f64,
    pub perturbed: Option<Perturbation>,
}

/// Everything a validation run decided (summary.json).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Summary {
    pub date: String,
    pub commit: String,
    pub engine: String,
    pub device: String,
    pub cases: Vec<CaseSummary>,
    pub results: Vec<MetricResult>,
    pub wall_time_s: f64,
    /// The stored references compared with, and how they were found.
    #[serde(default)]
    pub references: String,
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
    /// (engine name, record): talus first, then LIGGGHTS and YADE.
    pub records: Vec<(String, RunRecord)>,
}

pub struct Options {
    pub reference_dir: PathBuf,
    /// How the reference folder was found (`--references`, ...), for the
    /// summary.
    pub found_by: &'static str,
    pub cases: Vec<String>,
    pub engine: EngineSetup,
    pub perturbation: Option<Perturbation>,
}

/// Runs and judges every case.
pub fn validate(
    options: &Options,
    progress: &(dyn Fn(&str, u64, u64) + Sync),
) -> Result<(Summary, Vec<CaseRuns>)> {
    let started = std::time::Instant::now();
    let thresholds_file = options.reference_dir.join("thresholds.toml");
    let thresholds = Thresholds::load(&thresholds_file)?;
    let mut runs = Vec::new();
    let mut results = Vec::new();
    let mut cases = Vec::new();
    let (mut engine_name, mut device) = (String::new(), String::new());
    check_case_list(options, &thresholds, &thresholds_file)?;
    // Every case's set-up first (scenario, stored references, metrics the
    // references can give): a configuration error stops the run before
    // any simulation.
    let mut prepared = Vec::new();
    for case in &options.cases {
        let rules = thresholds.cases[case].clone();
        let path = options.reference_dir.join(case).join("scenario.toml");
        let scenario = Scenario::load(&path, LoadOptions::default())?;
        for &(metric, _) in &rules.metrics {
            if let Some(why) = metric.unavailable(&scenario, rules.sampling_box) {
                return Err(Error::Input(InputError::key(
                    &thresholds_file,
                    &format!("cases.{case}.metrics.{}", metric.name()),
                    format!("case `{case}` cannot produce this metric: {why}"),
                    "remove the metric from the case, or fix the case's sampling box",
                )));
            }
        }
        let liggghts = reference::load(&scenario, Code::Liggghts)?;
        let yade = reference::load(&scenario, Code::Yade)?;
        let sampling = sampling_box(&rules);
        for (code, stored) in [("LIGGGHTS", &liggghts), ("YADE", &yade)] {
            let evaluated = Evaluated::new(&scenario, &stored.record, sampling, rules.slab_m);
            for &(metric, _) in &rules.metrics {
                // A metric the references cannot give is the case's set-up
                // (an empty sampling box, a sample without contacts).
                if let Err(why) = evaluated.value(metric) {
                    return Err(Error::Input(InputError::key(
                        &thresholds_file,
                        &format!("cases.{case}.metrics.{}", metric.name()),
                        format!("cannot be computed from the stored {code} reference: {why}"),
                        "fix the case's sampling box (it must hold part of the bed), or remove the metric",
                    )));
                }
            }
        }
        prepared.push((case, path, rules, scenario, liggghts, yade));
    }
    for (case, path, rules, scenario, liggghts, yade) in prepared {
        let mut run_scenario = scenario.clone();
        if let Some(p) = options.perturbation {
            p.apply(&mut run_scenario);
        }
        let record = run_talus(&run_scenario, &options.engine, &|step| {
            progress(case, step, scenario.run.steps)
        })?;
        engine_name.clone_from(&record.engine);
        device.clone_from(&record.device);
        cases.push(CaseSummary {
            case: case.clone(),
            scenario: path.display().to_string(),
            wall_time_s: record.wall_time_s,
            perturbed: options.perturbation,
        });
        let sampling = sampling_box(&rules);
        let talus = Evaluated::new(&scenario, &record, sampling, rules.slab_m);
        let l = Evaluated::new(&scenario, &liggghts.record, sampling, rules.slab_m);
        let y = Evaluated::new(&scenario, &yade.record, sampling, rules.slab_m);
        for &(metric, rule) in &rules.metrics {
            results.push(judge(case, metric, rule, &talus, &y, &l));
        }
        runs.push(CaseRuns {
            case: case.clone(),
            scenario,
            thresholds: rules,
            records: vec![
                (record.engine.clone(), record),
                ("liggghts".to_string(), liggghts.record),
                ("yade".to_string(), yade.record),
            ],
        });
    }
    Ok((
        Summary {
            date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
            commit: git_commit(&options.reference_dir),
            engine: engine_name,
            device,
            cases,
            results,
            wall_time_s: started.elapsed().as_secs_f64(),
            references: format!(
                "{} (from {})",
                options.reference_dir.display(),
                options.found_by
            ),
        },
        runs,
    ))
}

fn sampling_box(rules: &CaseThresholds) -> Option<SamplingBox> {
    rules
        .sampling_box
        .map(|(min_m, max_m)| SamplingBox { min_m, max_m })
}

/// Refuses a case list with a repeated name, or a name that is not a
/// case folder with a thresholds table, listing the known cases.
fn check_case_list(options: &Options, thresholds: &Thresholds, file: &Path) -> Result<()> {
    let known: Vec<&str> = thresholds
        .cases
        .keys()
        .map(String::as_str)
        .filter(|c| {
            options
                .reference_dir
                .join(c)
                .join("scenario.toml")
                .is_file()
        })
        .collect();
    for (k, case) in options.cases.iter().enumerate() {
        if options.cases[..k].contains(case) {
            return Err(Error::Input(InputError::new(
                file,
                crate::error::Location::File,
                format!("case `{case}` is asked for twice"),
                "name each case once in --cases",
            )));
        }
        let folder = options.reference_dir.join(case).join("scenario.toml");
        if !known.contains(&case.as_str()) {
            let why = if thresholds.cases.contains_key(case) {
                format!("has a thresholds table but no {}", folder.display())
            } else if folder.is_file() {
                format!("has {} but no [cases.{case}] table", folder.display())
            } else {
                "is not a case here".to_string()
            };
            return Err(Error::Input(InputError::new(
                file,
                crate::error::Location::File,
                format!("case `{case}` {why}"),
                format!(
                    "use one of the cases of {}: {} (a case is a folder with scenario.toml and a [cases.NAME] table)",
                    options.reference_dir.display(),
                    known.join(", ")
                ),
            )));
        }
    }
    Ok(())
}

fn run_talus(
    scenario: &Scenario,
    engine: &EngineSetup,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunRecord> {
    match engine {
        EngineSetup::Cpu { threads } => {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(*threads)
                .build()
                .map_err(|e| Error::Tool {
                    program: "talus".into(),
                    message: format!("cannot start the worker threads: {e}"),
                    fix: "give fewer --threads".into(),
                })?;
            pool.install(|| {
                let mut e = CpuEngine::new(scenario)?;
                driver::run(scenario, &mut e, progress)
            })
        }
        EngineSetup::Gpu => {
            let mut e: Box<dyn Engine> = Box::new(GpuEngine::new(
                GpuContext::new().map_err(|e| Error::Gpu(e.to_string()))?,
                scenario,
            )?);
            driver::run(scenario, e.as_mut(), progress)
        }
    }
}

fn judge(
    case: &str,
    metric: Metric,
    rule: Rule,
    talus: &Evaluated,
    yade: &Evaluated,
    liggghts: &Evaluated,
) -> MetricResult {
    let (t, y, l) = (
        talus.value(metric),
        yade.value(metric),
        liggghts.value(metric),
    );
    let mut result = MetricResult {
        case: case.to_string(),
        metric: metric.name().to_string(),
        unit: metric.unit().to_string(),
        talus: t.as_ref().ok().copied(),
        yade: y.as_ref().ok().copied(),
        liggghts: l.as_ref().ok().copied(),
        spread: None,
        tolerance: None,
        theory: rule.theory,
        verdict: Verdict::Fail,
        note: String::new(),
    };
    let (t, y, l) = match (t, y, l) {
        (Ok(t), Ok(y), Ok(l)) => (t, y, l),
        (t, y, l) => {
            let why: Vec<String> = [("talus", t), ("yade", y), ("liggghts", l)]
                .into_iter()
                .filter_map(|(who, v)| v.err().map(|e| format!("{who}: {e}")))
                .collect();
            result.note = format!("not computed ({})", why.join("; "));
            return result;
        }
    };
    let spread = (y - l).abs();
    let tolerance = rule.tolerance(spread);
    result.spread = Some(spread);
    result.tolerance = Some(tolerance);
    let mut failures = Vec::new();
    for (who, r) in [("YADE", y), ("LIGGGHTS", l)] {
        // Written so that a NaN fails.
        let within = (t - r).abs() <= tolerance;
        if !within {
            failures.push(format!(
                "|talus − {who}| = {:.3e} > {tolerance:.3e}",
                (t - r).abs()
            ));
        }
    }
    if let Some((lo, hi)) = rule.theory {
        if !(lo..=hi).contains(&t) {
            failures.push(format!("outside the theory band [{lo:e}, {hi:e}]"));
        }
    }
    if failures.is_empty() {
        result.verdict = Verdict::Pass;
    } else {
        result.note = failures.join("; ");
    }
    result
}

/// The checkout's commit, or "unknown" outside a git work tree.
fn git_commit(dir: &Path) -> String {
    std::process::Command::new("git")
        .args(["rev-parse", "--short=12", "HEAD"])
        .current_dir(dir)
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
        .unwrap_or_else(|| "unknown".to_string())
}
