//! `talus export` and `talus reference`: a scenario's input for the reference
//! codes, and their runs stored as references.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};

use talus::refcodes::{self, reference as stored, Code};
use talus::scenario::{LoadOptions, Scenario};
use talus::validate as validation;

use crate::CodeChoice;

pub(crate) fn export(
    path: &Path,
    to: Code,
    out: &Path,
    ranks: usize,
    realization: u32,
) -> Result<()> {
    let scenario = Scenario::load(
        path,
        LoadOptions {
            realization,
            ..LoadOptions::default()
        },
    )?;
    let mut files = match to {
        Code::Liggghts => refcodes::liggghts::files(&scenario)?,
        Code::Yade => refcodes::yade::files(&scenario)?,
    };
    let jobs = stored::import::job_files(&scenario, to, ranks, &files);
    files.extend(jobs);
    refcodes::write_files(out, &files)?;
    println!(
        "talus export: {} for {} in {} (run there: sh job.sh, {} {}; or sbatch job.slurm; then talus reference CASE --import {})",
        scenario.name,
        to.name(),
        out.display(),
        ranks,
        if to == Code::Liggghts { "MPI rank(s)" } else { "thread(s)" },
        out.display()
    );
    Ok(())
}

/// A case name (under the references folder), a case folder or a scenario
/// file, as a scenario path.
fn case_scenario(case: &Path, references: Option<&Path>) -> Result<PathBuf> {
    let dir = super::case::references_dir(references);
    let candidates = [
        case.to_path_buf(),
        case.join("scenario.toml"),
        dir.join(case).join("scenario.toml"),
    ];
    candidates
        .into_iter()
        .find(|p| p.is_file())
        .with_context(|| {
            format!(
                "no case `{}`: neither a scenario file, a folder with scenario.toml, nor a case of {} (known there: {}) (fix: give a case name there, --references DIR for another folder, a case folder or a scenario file)",
                case.display(),
                dir.display(),
                super::case::known_cases(&dir).join(", ")
            )
        })
}

/// The realizations a case stores per code (YADE, LIGGGHTS) and its
/// design's count, as the thresholds.toml beside its folder declares (1
/// when it declares none, or has no table there).
fn declared_realizations(scenario_path: &Path) -> Result<(u32, u32, u32)> {
    let Some(case_dir) = scenario_path.parent() else {
        return Ok((1, 1, 1));
    };
    let file = case_dir
        .parent()
        .unwrap_or(Path::new("."))
        .join("thresholds.toml");
    let name = std::fs::canonicalize(case_dir)
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()));
    if !file.is_file() || name.is_none() {
        return Ok((1, 1, 1));
    }
    let thresholds = validation::thresholds::Thresholds::load(&file)?;
    Ok(thresholds
        .cases
        .get(&name.unwrap_or_default())
        .map_or((1, 1, 1), |c| {
            (
                c.stored(Code::Yade),
                c.stored(Code::Liggghts),
                c.realizations,
            )
        }))
}

/// What `talus reference` runs: which codes, realizations and how.
pub(crate) struct ReferenceRun<'a> {
    /// One case, or (None) every case of `suite`.
    pub(crate) case: Option<&'a Path>,
    pub(crate) suite: Option<validation::Suite>,
    pub(crate) references: Option<&'a Path>,
    pub(crate) choice: CodeChoice,
    pub(crate) np: usize,
    pub(crate) only: Option<u32>,
    /// K realizations of a case whose thresholds table declares none yet.
    pub(crate) realizations: Option<u32>,
    pub(crate) jobs: Option<usize>,
    /// A job folder run elsewhere, to store instead of running a code.
    pub(crate) import: Option<&'a Path>,
}

pub(crate) fn reference(run: ReferenceRun) -> Result<()> {
    let case = match (run.case, run.suite) {
        (Some(case), _) => case,
        (None, Some(validation::Suite::Contact)) => {
            return contact_suite(run.references, run.choice, run.jobs)
        }
        (None, Some(suite)) => {
            for case in suite.cases() {
                reference(ReferenceRun {
                    case: Some(Path::new(case)),
                    suite: None,
                    ..run
                })?;
            }
            return Ok(());
        }
        (None, None) => {
            anyhow::bail!("give a case or --suite (fix: e.g. `talus reference collision-pair`)")
        }
    };
    let ReferenceRun {
        references,
        choice,
        np,
        only,
        realizations: asked,
        jobs,
        import,
        ..
    } = run;
    let path = case_scenario(case, references)?;
    if let Some(dir) = import {
        return import_job(&path, dir);
    }
    let (stored_yade, stored_liggghts, declared) = match (declared_realizations(&path)?, asked) {
        (declared, None) => declared,
        ((_, _, 1), Some(k)) if k == 1 || (3..=talus::scenario::realization::MAX_REALIZATIONS).contains(&k) => (k, k, k),
        ((_, _, 1), Some(k)) => anyhow::bail!(
            "--realizations {k}: a case has 1 (deterministic) or 3 to {} realizations (fix: give e.g. 8)",
            talus::scenario::realization::MAX_REALIZATIONS
        ),
        ((_, _, declared), Some(k)) if k == declared => (k, k, k),
        ((_, _, declared), Some(k)) => anyhow::bail!(
            "--realizations {k}: the case's thresholds table declares realizations = {declared} (fix: leave --realizations out, or change the table)"
        ),
    };
    let storage = stored::Storage::of(declared);
    let count = |code: Code| match code {
        Code::Yade => stored_yade,
        Code::Liggghts => stored_liggghts,
    };
    let most = stored_yade.max(stored_liggghts);
    let realizations: Vec<u32> = match only {
        Some(k) if k >= most => anyhow::bail!(
            "--realization {k}: the case stores {most} realization(s), 0 to {} (fix: give one of them, or change `realizations` in its thresholds table)",
            most - 1
        ),
        Some(k) => vec![k],
        None => (0..most).collect(),
    };
    let codes = match choice {
        CodeChoice::Liggghts => vec![Code::Liggghts],
        CodeChoice::Yade => vec![Code::Yade],
        CodeChoice::All => Code::ALL.to_vec(),
    };
    // Every binary and realization first, so a missing one stops the job
    // before any run.
    for &code in &codes {
        stored::locate(code)?;
    }
    let scenarios: Vec<Scenario> = realizations
        .iter()
        .map(|&k| {
            Ok(Scenario::load(
                &path,
                LoadOptions {
                    realization: k,
                    ..LoadOptions::default()
                },
            )?)
        })
        .collect::<Result<_>>()?;
    // The longest runs (YADE's) first, so the last to finish is short.
    let mut work: Vec<(usize, Code)> = Vec::new();
    for code in [Code::Yade, Code::Liggghts] {
        if codes.contains(&code) {
            work.extend(
                (0..scenarios.len())
                    .filter(|&i| scenarios[i].realization < count(code))
                    .map(|i| (i, code)),
            );
        }
    }
    if work.is_empty() {
        anyhow::bail!(
            "--realization {}: no chosen code stores it (fix: give a realization below the code's stored_realizations)",
            only.unwrap_or(0)
        );
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = jobs
        .unwrap_or((cores / np.max(1)).max(1))
        .clamp(1, work.len());
    let report = |scenario: &Scenario,
                  code: Code,
                  record: &talus::record::RunRecord,
                  meta: &stored::ReferenceMeta| {
        let last = record.samples.last().expect("a reference samples its end");
        println!(
            "talus reference: {}{} with {} ({}) in {:.1} s: {} steps, final kinetic energy {:.4e} J, {} contacts, {} spheres; stored in {}",
            scenario.name,
            match storage {
                stored::Storage::Single => String::new(),
                stored::Storage::Ensemble => format!(" realization {}", scenario.realization),
            },
            code.name(),
            meta.version,
            meta.wall_time_s,
            meta.steps,
            last.kinetic_energy_j(),
            last.n_contacts,
            last.n_spheres,
            stored::reference_dir(scenario, code, storage).display()
        );
    };
    if work.len() == 1 {
        let (i, code) = work[0];
        let scenario = &scenarios[i];
        let bar = ProgressBar::new(scenario.run.steps).with_style(
            ProgressStyle::with_template(&format!(
                "{} {{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} steps, eta {{eta}}",
                code.name()
            ))
            .expect("valid template")
            .progress_chars("=> "),
        );
        let (record, meta) =
            stored::run_and_store(scenario, code, np, storage, &|step| bar.set_position(step))?;
        bar.finish_and_clear();
        report(scenario, code, &record, &meta);
    } else {
        eprintln!(
            "talus reference: {} runs ({} realization(s) x {} code(s)), {jobs} at a time",
            work.len(),
            scenarios.len(),
            codes.len()
        );
        let next = std::sync::atomic::AtomicUsize::new(0);
        let first_error: std::sync::Mutex<Option<anyhow::Error>> = std::sync::Mutex::new(None);
        std::thread::scope(|scope| {
            for _ in 0..jobs {
                scope.spawn(|| loop {
                    if first_error.lock().expect("not poisoned").is_some() {
                        return;
                    }
                    let w = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&(i, code)) = work.get(w) else {
                        return;
                    };
                    let scenario = &scenarios[i];
                    match stored::run_and_store(scenario, code, np, storage, &|_| {}) {
                        Ok((record, meta)) => report(scenario, code, &record, &meta),
                        Err(e) => {
                            first_error
                                .lock()
                                .expect("not poisoned")
                                .get_or_insert(e.into());
                        }
                    }
                });
            }
        });
        if let Some(e) = first_error.into_inner().expect("not poisoned") {
            return Err(e);
        }
    }
    if only.is_none() && storage == stored::Storage::Ensemble {
        for &code in &codes {
            for removed in stored::prune_ensemble(&scenarios[0], code, count(code))? {
                println!(
                    "talus reference: removed {} (not part of the {} stored realizations)",
                    removed.display(),
                    count(code)
                );
            }
        }
    }
    Ok(())
}

/// `talus reference --suite contact`: every impact of the contact suite
/// run in the chosen codes (one process per core at a time) and stored in
/// reference/contact/.
fn contact_suite(references: Option<&Path>, choice: CodeChoice, jobs: Option<usize>) -> Result<()> {
    let dir = super::case::references_dir(references);
    let impacts = validation::contact::impacts(&dir.join("contact.toml"))?;
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let codes = match choice {
        CodeChoice::Liggghts => vec![Code::Liggghts],
        CodeChoice::Yade => vec![Code::Yade],
        CodeChoice::All => Code::ALL.to_vec(),
    };
    for code in codes {
        let bar = ProgressBar::new(impacts.len() as u64).with_style(
            ProgressStyle::with_template(&format!(
                "{} {{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} impacts",
                code.name()
            ))
            .expect("valid template")
            .progress_chars("=> "),
        );
        let provenance = validation::contact::references::run_and_store(
            &dir,
            code,
            &impacts,
            jobs.unwrap_or(cores),
            &|done, _| bar.set_position(done as u64),
        )?;
        bar.finish_and_clear();
        println!(
            "talus reference: the contact suite's {} impacts with {} ({}) in {:.0} s, {} not expressed; stored in {}",
            provenance.impacts,
            code.name(),
            provenance.version,
            provenance.wall_time_s,
            provenance.not_expressed,
            dir.join(validation::contact::references::FOLDER).display()
        );
    }
    Ok(())
}

/// `talus reference CASE --import DIR`: the job folder's run, checked
/// against the case's scenario at the job's realization, stored.
fn import_job(path: &Path, dir: &Path) -> Result<()> {
    let manifest = stored::import::read_manifest(dir)?;
    let (_, _, declared) = declared_realizations(path)?;
    if manifest.realization >= declared {
        anyhow::bail!(
            "{}: realization {} of a case with {declared} (fix: import it into the case it was exported from, or declare realizations in its thresholds table)",
            dir.join(stored::import::MANIFEST).display(),
            manifest.realization
        );
    }
    let scenario = Scenario::load(
        path,
        LoadOptions {
            realization: manifest.realization,
            ..LoadOptions::default()
        },
    )?;
    let (code, record, meta) = stored::import::import(&scenario, dir)?;
    let storage = stored::Storage::of(declared);
    let stored_in = stored::store_imported(&scenario, code, storage, &record, &meta)?;
    println!(
        "talus reference: imported {} realization {} by {} ({}, {}) from {}: {} steps in {:.0} s; stored in {}",
        scenario.name,
        scenario.realization,
        code.name(),
        meta.version,
        record.device,
        dir.display(),
        meta.steps,
        meta.wall_time_s,
        stored_in.display()
    );
    Ok(())
}
