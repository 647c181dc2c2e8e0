//! `talus validate`: the cases run and compared with the references, the
//! verdict printed and written.

use std::path::Path;
use std::process::ExitCode;

use anyhow::Result;
use indicatif::{ProgressBar, ProgressStyle};

use talus::output;
use talus::validate::{self as validation, Perturbation};

use super::{engine_setup, reference_folder};
use crate::ValidateArgs;

/// Refuses, before any case runs, outputs that could not be written at
/// the end: a --junit path that is a folder or in a missing one, a
/// --history file that is not a talus history.
fn check_outputs(a: &ValidateArgs) -> Result<()> {
    if let Some(file) = &a.junit {
        if file.is_dir() {
            anyhow::bail!(
                "--junit {}: is a folder (fix: give a file path, e.g. {})",
                file.display(),
                file.join("junit.xml").display()
            );
        }
        // Its folder may be the report's, which validate creates.
        let parent = file.parent().filter(|p| !p.as_os_str().is_empty());
        if parent.is_some_and(|p| !p.is_dir() && Some(p) != a.report.as_deref()) {
            anyhow::bail!(
                "--junit {}: the folder {} does not exist (fix: create it, or give another path)",
                file.display(),
                parent.unwrap_or(Path::new(".")).display()
            );
        }
    }
    if let Some(file) = &a.history {
        if file.exists() {
            validation::history::read(file)?;
        } else if file
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .is_some_and(|p| !p.is_dir())
        {
            anyhow::bail!(
                "--history {}: its folder does not exist (fix: create it, or give another path)",
                file.display()
            );
        }
    }
    if let Some(dir) = &a.report {
        if dir.exists() && !dir.is_dir() {
            anyhow::bail!(
                "--report {}: is a file (fix: give a folder path)",
                dir.display()
            );
        }
    }
    Ok(())
}

pub(crate) fn validate(a: ValidateArgs) -> Result<ExitCode> {
    check_outputs(&a)?;
    // Held to the end: a second validate into the same report folder is
    // refused instead of interleaving its files with this one's.
    let lock = a
        .report
        .as_deref()
        .map(|dir| output::lock::FolderLock::acquire(dir, "validate"))
        .transpose()?;
    let outcome = validate_locked(a);
    if let (Err(_), Some(lock)) = (&outcome, lock) {
        lock.abandon();
    }
    outcome
}

fn validate_locked(a: ValidateArgs) -> Result<ExitCode> {
    let engine = engine_setup(a.engine, a.threads)?;
    let perturbation = a
        .perturb
        .as_deref()
        .map(|text| {
            text.parse::<Perturbation>()
                .map_err(|why| anyhow::anyhow!("--perturb {text}: {why}"))
        })
        .transpose()?;
    let given_folder = a.references.is_some();
    let (reference_dir, found_by) = reference_folder(a.references)?;
    let bar = ProgressBar::new(1).with_style(
        ProgressStyle::with_template("{msg} {elapsed_precise} [{bar:40}] {pos}/{len} steps")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let (summary, runs) = if a.suite == validation::Suite::Contact {
        if a.perturb.is_some() {
            anyhow::bail!(
                "--perturb with --suite contact: the contact suite builds its own impacts, each gated against theory, and takes no perturbation (fix: leave --perturb out, or validate another suite)"
            );
        }
        let file = reference_dir.join("contact.toml");
        let summary = validation::contact::validate(&engine, &file, a.cases.as_deref(), &|test| {
            bar.set_message(test.to_string());
        })?;
        (summary, Vec::new())
    } else {
        let cases = match a.cases {
            Some(cases) => cases,
            None if given_folder => folder_cases(&reference_dir, a.suite)?,
            None => a.suite.cases().iter().map(|c| c.to_string()).collect(),
        };
        let options = validation::Options {
            reference_dir,
            found_by,
            cases,
            engine,
            perturbation,
            realizations: a.realizations,
            realization_offset: a.realization_offset,
        };
        validation::validate(&options, &|case, step, steps| {
            bar.set_message(case.to_string());
            bar.set_length(steps);
            bar.set_position(step);
        })?
    };
    bar.finish_and_clear();
    if let Some(file) = &a.history {
        validation::history::append(file, &summary)?;
    }
    if let Some(dir) = &a.report {
        let history = a
            .history
            .as_deref()
            .map(validation::history::read)
            .transpose()?;
        talus::report::write(dir, &summary, &runs, history.as_ref(), None)?;
    }
    if let Some(file) = &a.junit {
        let xml = talus::report::junit::junit_xml(&summary);
        talus::io::write_atomically(file, |w| std::io::Write::write_all(w, xml.as_bytes()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", talus::report::table_text(&summary));
        let failed = summary
            .results
            .iter()
            .filter(|r| r.verdict == validation::Verdict::Fail)
            .count();
        println!(
            "talus validate: {}{} on {} [{}] against {}, {} cases, {} metrics, {failed} failed, {:.1} s{}",
            if summary.passed() { "PASS" } else { "FAIL" },
            perturbation.map_or(String::new(), |p| format!(
                " (talus perturbed by {p}, the references not)"
            )),
            summary.engine,
            summary.device,
            summary.references,
            summary.cases.len(),
            summary.results.len(),
            summary.wall_time_s,
            a.report.as_ref().map_or(String::new(), |d| format!(
                "; report in {}",
                d.join("index.html").display()
            ))
        );
    }
    Ok(if summary.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

/// The cases a folder given with --references validates without --cases:
/// the suite's cases it holds, or, holding none of them (a folder of one's
/// own cases), every case its thresholds.toml has a folder for.
fn folder_cases(dir: &std::path::Path, suite: validation::Suite) -> Result<Vec<String>> {
    let thresholds = validation::thresholds::Thresholds::load(&dir.join("thresholds.toml"))?;
    let held: Vec<String> = thresholds
        .cases
        .keys()
        .filter(|c| dir.join(c.as_str()).join("scenario.toml").is_file())
        .cloned()
        .collect();
    let of_suite: Vec<String> = suite
        .cases()
        .iter()
        .filter(|c| held.iter().any(|h| h == *c))
        .map(|c| c.to_string())
        .collect();
    let cases = if of_suite.is_empty() { held } else { of_suite };
    if cases.is_empty() {
        anyhow::bail!(
            "{}: no case with a folder and a [cases.NAME] table (fix: add one: README, \"Adding a case\")",
            dir.join("thresholds.toml").display()
        );
    }
    Ok(cases)
}
