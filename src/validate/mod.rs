//! `talus validate`: runs the cases of a suite on a talus engine, reads the
//! stored LIGGGHTS and YADE references of the same setups, computes every
//! metric of `reference/thresholds.toml` for all three with one code, and
//! gives a verdict per metric (DESIGN.md's comparison rule).

pub mod case_metrics;
pub mod curves;
pub mod history;
pub mod perturbation;
pub mod sensitivity;
pub mod statistics;
pub mod thresholds;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::engine::choice::{self, Chosen};
use crate::engine::driver;
use crate::engine::gpu::context::GpuContext;
use crate::error::{Error, InputError, Result};
use crate::metrics::bed::SamplingBox;
use crate::record::RunRecord;
use crate::refcodes::reference;
use crate::refcodes::reference::Storage;
use crate::refcodes::Code;
use crate::scenario::{LoadOptions, Scenario};
use case_metrics::{Evaluated, Metric};
pub use perturbation::Perturbation;
use statistics::EnsembleTest;
use thresholds::{CaseThresholds, Rule, Scale, Thresholds};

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

/// One case's set-up, checked before anything runs.
struct Prepared {
    case: String,
    path: PathBuf,
    rules: CaseThresholds,
    /// Realization k of the scenario, for k in 0..K (the references').
    scenarios: Vec<Scenario>,
    liggghts: Vec<RunRecord>,
    yade: Vec<RunRecord>,
    /// Talus's realizations.
    talus_realizations: Vec<u32>,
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
    if options.realizations == Some(0) {
        return Err(Error::Input(InputError::new(
            &thresholds_file,
            crate::error::Location::File,
            "--realizations 0: talus must run at least one realization",
            "give --realizations 1 or more, or leave it out",
        )));
    }
    // Every case's set-up first (scenario, stored references, metrics the
    // references can give): a configuration error stops the run before
    // any simulation.
    let mut prepared = Vec::new();
    for case in &options.cases {
        prepared.push(prepare(case, options, &thresholds, &thresholds_file)?);
    }
    // The false-alarm rate is shared by the run's ensemble metrics.
    let ensemble_metrics: usize = prepared
        .iter()
        .filter(|p| p.rules.is_ensemble())
        .map(|p| p.rules.metrics.len())
        .sum();
    let alpha = thresholds.false_alarm_rate / ensemble_metrics.max(1) as f64;
    for p in prepared {
        let case = &p.case;
        let sampling = sampling_box(&p.rules);
        let mut talus_records = Vec::new();
        let mut wall_time_s = 0.0;
        let total = p.talus_realizations.len() as u64;
        for (i, &k) in p.talus_realizations.iter().enumerate() {
            let load = LoadOptions {
                realization: k,
                ..LoadOptions::default()
            };
            let run_scenario = match options.perturbation {
                None => Scenario::load(&p.path, load)?,
                Some(perturbation) => Scenario::load_edited(
                    &p.path,
                    // A deliberate change may cross the time-step check
                    // that guards a user's own scenario.
                    LoadOptions {
                        force_dt: true,
                        ..load
                    },
                    |t| perturbation.edit(t),
                )?,
            };
            let steps = run_scenario.run.steps;
            let label = if total > 1 {
                format!("{case} [{}/{total}]", i + 1)
            } else {
                case.clone()
            };
            let record = run_talus(&run_scenario, &options.engine, &|step| {
                progress(&label, step, steps)
            })?;
            engine_name.clone_from(&record.engine);
            device.clone_from(&record.device);
            wall_time_s += record.wall_time_s;
            talus_records.push(record);
        }
        cases.push(CaseSummary {
            case: case.clone(),
            scenario: p.path.display().to_string(),
            wall_time_s,
            perturbed: options.perturbation,
            talus_realizations: p.talus_realizations.len() as u32,
            first_realization: p.talus_realizations[0],
            reference_realizations: p.liggghts.len().min(p.yade.len()) as u32,
        });
        // Metrics of talus's realization k are computed with the
        // unperturbed scenario of that realization (its walls, events and
        // material are what the references ran).
        let talus_values = values_of(&p, &talus_records, &p.talus_realizations, sampling)?;
        let all: Vec<u32> = (0..p.scenarios.len() as u32).collect();
        let liggghts_values = values_of(&p, &p.liggghts, &all, sampling)?;
        let yade_values = values_of(&p, &p.yade, &all, sampling)?;
        for (m, &(metric, rule)) in p.rules.metrics.iter().enumerate() {
            let pick = |values: &[Vec<std::result::Result<f64, String>>]| -> Vec<std::result::Result<f64, String>> {
                values.iter().map(|v| v[m].clone()).collect()
            };
            let (t, y, l) = (
                pick(&talus_values),
                pick(&yade_values),
                pick(&liggghts_values),
            );
            results.push(match rule {
                Rule::Single { .. } => judge(case, metric, rule, &t[0], &y[0], &l[0]),
                Rule::Ensemble { .. } => judge_ensemble(case, metric, rule, &t, &y, &l, alpha),
            });
        }
        let bands = curves::bands(
            &p.scenarios[0],
            &[
                (
                    talus_records[0].engine.clone(),
                    talus_records.iter().collect(),
                ),
                ("liggghts".to_string(), p.liggghts.iter().collect()),
                ("yade".to_string(), p.yade.iter().collect()),
            ],
            sampling.map(|b| (b, p.rules.slab_m)),
        );
        runs.push(CaseRuns {
            case: case.clone(),
            scenario: p.scenarios[0].clone(),
            thresholds: p.rules.clone(),
            bands,
            records: vec![
                (
                    talus_records[0].engine.clone(),
                    talus_records.swap_remove(0),
                ),
                ("liggghts".to_string(), p.liggghts[0].clone()),
                ("yade".to_string(), p.yade[0].clone()),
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
            false_alarm_rate: thresholds.false_alarm_rate,
            alpha_per_metric: if ensemble_metrics > 0 { alpha } else { 0.0 },
        },
        runs,
    ))
}

/// Loads a case's scenario realizations and stored references and checks
/// that every metric can be computed from them.
fn prepare(
    case: &str,
    options: &Options,
    thresholds: &Thresholds,
    thresholds_file: &Path,
) -> Result<Prepared> {
    let rules = thresholds.cases[case].clone();
    let path = options.reference_dir.join(case).join("scenario.toml");
    let storage = Storage::of(rules.realizations);
    let mut scenarios = Vec::new();
    let (mut liggghts, mut yade) = (Vec::new(), Vec::new());
    for k in 0..rules.stored_yade.max(rules.stored_liggghts) {
        let scenario = Scenario::load(
            &path,
            LoadOptions {
                realization: k,
                ..LoadOptions::default()
            },
        )?;
        if k == 0 {
            for &(metric, _) in &rules.metrics {
                if let Some(why) = metric.unavailable(&scenario, rules.sampling_box) {
                    return Err(Error::Input(InputError::key(
                        thresholds_file,
                        &format!("cases.{case}.metrics.{}", metric.name()),
                        format!("case `{case}` cannot produce this metric: {why}"),
                        "remove the metric from the case, or fix the case's sampling box",
                    )));
                }
            }
        }
        let sampling = sampling_box(&rules);
        for code in [Code::Liggghts, Code::Yade] {
            if k >= rules.stored(code) {
                continue;
            }
            let stored = reference::load_in(&scenario, code, storage)?;
            let evaluated = Evaluated::new(&scenario, &stored.record, sampling, rules.slab_m);
            for &(metric, _) in &rules.metrics {
                // A metric the references cannot give is the case's set-up
                // (an empty sampling box, a sample without contacts).
                if let Err(why) = evaluated.value(metric) {
                    return Err(Error::Input(InputError::key(
                        thresholds_file,
                        &format!("cases.{case}.metrics.{}", metric.name()),
                        format!("cannot be computed from the stored {} reference{}: {why}", code.name(), realization_label(storage, k)),
                        "fix the case's sampling box (it must hold part of the bed), or remove the metric",
                    )));
                }
            }
            match code {
                Code::Liggghts => liggghts.push(stored.record),
                Code::Yade => yade.push(stored.record),
            }
        }
        scenarios.push(scenario);
    }
    // A perturbation the scenario's rules refuse stops the run here, before
    // anything runs.
    if let Some(perturbation) = options.perturbation {
        Scenario::load_edited(
            &path,
            LoadOptions {
                force_dt: true,
                ..LoadOptions::default()
            },
            |t| perturbation.edit(t),
        )
        .map_err(|mut e| {
            e.message = format!("--perturb {perturbation}: {}", e.message);
            e
        })?;
    }
    let talus_realizations = if rules.is_ensemble() {
        let n = options.realizations.unwrap_or(rules.realizations);
        let first = options.realization_offset;
        (first..first.saturating_add(n)).collect()
    } else {
        vec![0]
    };
    Ok(Prepared {
        case: case.to_string(),
        path,
        rules,
        scenarios,
        liggghts,
        yade,
        talus_realizations,
    })
}

fn realization_label(storage: Storage, k: u32) -> String {
    match storage {
        Storage::Single => String::new(),
        Storage::Ensemble => format!(" of realization {k}"),
    }
}

/// Every metric of the case for each record (the record of realization
/// `realizations[i]`), in the rules' order.
fn values_of(
    p: &Prepared,
    records: &[RunRecord],
    realizations: &[u32],
    sampling: Option<SamplingBox>,
) -> Result<Vec<Vec<std::result::Result<f64, String>>>> {
    records
        .iter()
        .zip(realizations)
        .map(|(record, &k)| {
            let scenario = match p.scenarios.get(k as usize) {
                Some(s) => s.clone(),
                None => Scenario::load(
                    &p.path,
                    LoadOptions {
                        realization: k,
                        ..LoadOptions::default()
                    },
                )?,
            };
            let evaluated = Evaluated::new(&scenario, record, sampling, p.rules.slab_m);
            Ok(p.rules
                .metrics
                .iter()
                .map(|&(metric, _)| evaluated.value(metric))
                .collect())
        })
        .collect()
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
                let mut e = choice::open(Chosen::Cpu, scenario)?;
                driver::run(scenario, e.as_mut(), progress)
            })
        }
        EngineSetup::Gpu => {
            let mut e = choice::open(Chosen::Gpu(GpuContext::new()?), scenario)?;
            driver::run(scenario, e.as_mut(), progress)
        }
    }
}

fn judge(
    case: &str,
    metric: Metric,
    rule: Rule,
    t: &std::result::Result<f64, String>,
    y: &std::result::Result<f64, String>,
    l: &std::result::Result<f64, String>,
) -> MetricResult {
    let Rule::Single {
        floor,
        factor,
        theory,
    } = rule
    else {
        unreachable!("a single-realization rule");
    };
    let mut result = MetricResult {
        talus: t.as_ref().ok().copied(),
        yade: y.as_ref().ok().copied(),
        liggghts: l.as_ref().ok().copied(),
        ..MetricResult::failed(case, metric, theory)
    };
    let (t, y, l) = match (t, y, l) {
        (Ok(t), Ok(y), Ok(l)) => (*t, *y, *l),
        (t, y, l) => {
            let why: Vec<String> = [("talus", t), ("yade", y), ("liggghts", l)]
                .into_iter()
                .filter_map(|(who, v)| v.as_ref().err().map(|e| format!("{who}: {e}")))
                .collect();
            result.note = format!("not computed ({})", why.join("; "));
            return result;
        }
    };
    let spread = (y - l).abs();
    let tolerance = floor.max(factor * spread);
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
    if let Some((lo, hi)) = theory {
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

/// An ensemble metric's verdict (`statistics`): talus's mean against the
/// envelope of the two references' means.
fn judge_ensemble(
    case: &str,
    metric: Metric,
    rule: Rule,
    t: &[std::result::Result<f64, String>],
    y: &[std::result::Result<f64, String>],
    l: &[std::result::Result<f64, String>],
    alpha: f64,
) -> MetricResult {
    let Rule::Ensemble {
        margin,
        scale,
        theory,
    } = rule
    else {
        unreachable!("an ensemble rule");
    };
    let ok = |v: &[std::result::Result<f64, String>]| -> Vec<f64> {
        v.iter().filter_map(|x| x.as_ref().ok().copied()).collect()
    };
    let (tv, yv, lv) = (ok(t), ok(y), ok(l));
    let mean = |v: &[f64]| (!v.is_empty()).then(|| v.iter().sum::<f64>() / v.len() as f64);
    let mut result = MetricResult {
        talus: mean(&tv),
        yade: mean(&yv),
        liggghts: mean(&lv),
        realizations: Some(RealizationValues {
            talus: tv.clone(),
            yade: yv.clone(),
            liggghts: lv.clone(),
        }),
        ..MetricResult::failed(case, metric, theory)
    };
    let failed: Vec<String> = [("talus", t), ("yade", y), ("liggghts", l)]
        .into_iter()
        .flat_map(|(who, v)| {
            v.iter()
                .enumerate()
                .filter_map(move |(k, x)| x.as_ref().err().map(|e| format!("{who} #{k}: {e}")))
        })
        .collect();
    if !failed.is_empty() {
        result.note = format!("not computed ({})", failed.join("; "));
        return result;
    }
    let on_scale = |v: &[f64]| -> Option<Vec<f64>> {
        match scale {
            Scale::Linear => Some(v.to_vec()),
            Scale::Log => v.iter().map(|&x| (x > 0.0).then(|| x.ln())).collect(),
        }
    };
    let (Some(ts), Some(ys), Some(ls)) = (on_scale(&tv), on_scale(&yv), on_scale(&lv)) else {
        result.note = "a value <= 0 on the log scale".into();
        return result;
    };
    let mut test = statistics::envelope_test(&ts, &ys, &ls, margin, alpha);
    test.log_scale = scale == Scale::Log;
    let mut failures = Vec::new();
    if !test.passed {
        let b = &test.binding;
        failures.push(format!(
            "talus's mean is {:.2} standard errors beyond {}'s (critical {:.2}{})",
            b.statistic,
            b.reference,
            b.critical,
            if scale == Scale::Log {
                ", log scale"
            } else {
                ""
            }
        ));
    }
    if let (Some((lo, hi)), Some(m)) = (theory, result.talus) {
        if !(lo..=hi).contains(&m) {
            failures.push(format!(
                "talus's mean is outside the theory band [{lo:e}, {hi:e}]"
            ));
        }
    }
    result.spread = match (result.yade, result.liggghts) {
        (Some(y), Some(l)) => Some((y - l).abs()),
        _ => None,
    };
    result.ensemble = Some(test);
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

#[cfg(test)]
mod tests {
    use super::*;

    type Value = std::result::Result<f64, String>;

    fn single(floor: f64, factor: f64, theory: Option<(f64, f64)>) -> Rule {
        Rule::Single {
            floor,
            factor,
            theory,
        }
    }

    fn verdict(rule: Rule, t: Value, y: Value, l: Value) -> MetricResult {
        judge("case", Metric::PhiCentral, rule, &t, &y, &l)
    }

    #[test]
    fn a_single_value_passes_within_the_floor_of_both_references() {
        // Spread 1e-4: the floor 1e-3 is the tolerance.
        let rule = single(1e-3, 3.0, None);
        let r = verdict(rule, Ok(1.0012), Ok(1.0005), Ok(1.0006));
        assert_eq!(r.verdict, Verdict::Pass, "{}", r.note);
        assert_eq!(r.tolerance, Some(1e-3));
        assert_eq!(
            (r.talus, r.yade, r.liggghts),
            (Some(1.0012), Some(1.0005), Some(1.0006))
        );
        // 1.2e-3 from YADE, 1.1e-3 from LIGGGHTS: both named.
        let r = verdict(rule, Ok(1.0017), Ok(1.0005), Ok(1.0006));
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(
            r.note.contains("YADE") && r.note.contains("LIGGGHTS"),
            "{}",
            r.note
        );
    }

    #[test]
    fn a_single_value_passes_within_factor_times_the_references_spread() {
        // Spread 0.01 sets the tolerance 0.03 over the floor.
        let rule = single(1e-3, 3.0, None);
        let r = verdict(rule, Ok(1.02), Ok(1.0), Ok(1.01));
        assert_eq!(r.verdict, Verdict::Pass, "{}", r.note);
        assert!((r.tolerance.unwrap() - 0.03).abs() < 1e-12);
        // 0.035 from YADE, 0.025 from LIGGGHTS: one reference is enough to fail.
        let r = verdict(rule, Ok(1.035), Ok(1.0), Ok(1.01));
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(
            r.note.contains("YADE") && !r.note.contains("LIGGGHTS"),
            "{}",
            r.note
        );
    }

    #[test]
    fn a_single_value_outside_the_theory_band_fails_even_where_the_references_agree() {
        let rule = single(1e-3, 3.0, Some((0.499, 0.501)));
        assert_eq!(
            verdict(rule, Ok(0.5), Ok(0.5), Ok(0.5)).verdict,
            Verdict::Pass
        );
        let r = verdict(rule, Ok(0.502), Ok(0.502), Ok(0.502));
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.note.contains("theory band"), "{}", r.note);
    }

    #[test]
    fn a_single_value_that_is_nan_or_missing_fails() {
        let rule = single(1.0, 3.0, None);
        assert_eq!(
            verdict(rule, Ok(f64::NAN), Ok(0.5), Ok(0.5)).verdict,
            Verdict::Fail
        );
        let r = verdict(rule, Ok(0.5), Err("no contact".into()), Ok(0.5));
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.note.contains("yade: no contact"), "{}", r.note);
    }

    fn ensemble(scale: Scale, theory: Option<(f64, f64)>) -> Rule {
        Rule::Ensemble {
            margin: 0.0,
            scale,
            theory,
        }
    }

    fn values(mean: f64, spread: f64, n: usize) -> Vec<Value> {
        (0..n)
            .map(|k| Ok(mean + spread * (k as f64 / (n - 1) as f64 - 0.5)))
            .collect()
    }

    fn ensemble_verdict(rule: Rule, t: &[Value], y: &[Value], l: &[Value]) -> MetricResult {
        judge_ensemble("case", Metric::PhiCentral, rule, t, y, l, 0.01 / 19.0)
    }

    #[test]
    fn an_ensemble_mean_between_the_references_passes_and_one_far_beyond_fails() {
        let rule = ensemble(Scale::Linear, None);
        let (y, l) = (values(0.590, 0.01, 16), values(0.594, 0.01, 16));
        let r = ensemble_verdict(rule, &values(0.592, 0.01, 16), &y, &l);
        assert_eq!(r.verdict, Verdict::Pass, "{}", r.note);
        assert!((r.talus.unwrap() - 0.592).abs() < 1e-12);
        // The result carries each code's mean and their spread, which the
        // report and JSON show.
        assert!((r.yade.unwrap() - 0.590).abs() < 1e-12);
        assert!((r.liggghts.unwrap() - 0.594).abs() < 1e-12);
        assert!((r.spread.unwrap() - 0.004).abs() < 1e-12);
        // 16 evenly spaced values over 0.01 have σ = 0.01 √(16·17/12)/15 =
        // 3.2e-3, so SE 7.9e-4 per side and 1.1e-3 for the difference:
        // 0.01 above LIGGGHTS is 8.9 standard errors, beyond t ≈ 3.8.
        let r = ensemble_verdict(rule, &values(0.604, 0.01, 16), &y, &l);
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.note.contains("standard errors beyond"), "{}", r.note);
        assert_eq!(r.realizations.unwrap().talus.len(), 16);
    }

    #[test]
    fn an_ensemble_mean_outside_the_theory_band_fails_inside_the_envelope() {
        let rule = ensemble(Scale::Linear, Some((0.0, 0.591)));
        let (y, l) = (values(0.590, 0.01, 16), values(0.594, 0.01, 16));
        let r = ensemble_verdict(rule, &values(0.592, 0.01, 16), &y, &l);
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.note.contains("theory band"), "{}", r.note);
    }

    #[test]
    fn an_ensemble_on_the_log_scale_refuses_a_value_that_is_not_positive() {
        let rule = ensemble(Scale::Log, None);
        let mut t = values(1e-9, 1e-10, 4);
        t[2] = Ok(0.0);
        let r = ensemble_verdict(rule, &t, &values(1e-9, 1e-10, 4), &values(1e-9, 1e-10, 4));
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.note.contains("<= 0"), "{}", r.note);
        // A factor 10 is ln 10 = 2.3 on that scale, far beyond a spread of
        // 10 %.
        let r = ensemble_verdict(
            rule,
            &values(1e-8, 1e-9, 8),
            &values(1e-9, 1e-10, 8),
            &values(1e-9, 1e-10, 8),
        );
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.ensemble.unwrap().log_scale);
    }

    #[test]
    fn an_ensemble_with_a_realization_not_computed_fails_and_names_it() {
        let rule = ensemble(Scale::Linear, None);
        let mut y = values(0.590, 0.01, 4);
        y[3] = Err("empty sampling box".into());
        let r = ensemble_verdict(rule, &values(0.592, 0.01, 4), &y, &values(0.594, 0.01, 4));
        assert_eq!(r.verdict, Verdict::Fail);
        assert!(r.note.contains("yade #3: empty sampling box"), "{}", r.note);
    }
}
