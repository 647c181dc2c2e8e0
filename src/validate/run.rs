//! A validation run: every case's set-up checked, talus's realizations run
//! on the chosen engine, and every metric judged into the summary.

use std::path::Path;

use super::judge::{judge, judge_ensemble};
use super::prepare::{check_case_list, prepare, sampling_box, values_of};
use super::thresholds::{Rule, Thresholds};
use super::{curves, CaseRuns, CaseSummary, EngineSetup, Options, Summary};
use crate::engine::choice::{self, Chosen};
use crate::engine::driver;
use crate::engine::gpu::context::GpuContext;
use crate::error::{Error, InputError, Result};
use crate::record::RunRecord;
use crate::scenario::{LoadOptions, Scenario};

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
            machine: machine(),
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
            suite: None,
            figures: Vec::new(),
        },
        runs,
    ))
}

fn run_talus(
    scenario: &Scenario,
    engine: &EngineSetup,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<RunRecord> {
    match engine {
        EngineSetup::Cpu { threads } => {
            let pool = worker_pool(*threads)?;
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

/// The CPU engine's worker pool (0 threads: one per core).
pub(super) fn worker_pool(threads: usize) -> Result<rayon::ThreadPool> {
    rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| Error::Tool {
            program: "talus".into(),
            message: format!("cannot start the worker threads: {e}"),
            fix: "give fewer --threads".into(),
        })
}

/// The commit of the checkout `dir` is in, else of the current folder's,
/// else the one talus was built from (marked so), else "unknown".
pub(crate) fn git_commit(dir: &Path) -> String {
    let of = |dir: &Path| {
        std::process::Command::new("git")
            .args(["rev-parse", "--short=12", "HEAD"])
            .current_dir(dir)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    of(dir)
        .or_else(|| of(Path::new(".")))
        .or_else(|| option_env!("TALUS_BUILD_COMMIT").map(|c| format!("{c} (talus's build)")))
        .unwrap_or_else(|| "unknown".to_string())
}

/// The machine a run is made on: host name, CPU model and cores.
pub fn machine() -> String {
    let host = std::fs::read_to_string("/proc/sys/kernel/hostname")
        .map(|h| h.trim().to_string())
        .unwrap_or_else(|_| "unknown host".to_string());
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|info| {
            info.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|m| m.trim().to_string())
        })
        .unwrap_or_else(|| std::env::consts::ARCH.to_string());
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    format!("{host}: {cpu}, {cores} cores")
}
