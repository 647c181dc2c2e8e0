//! The commands' implementations, one command (or one family) per file,
//! and what several of them share: loading a scenario, finding the stored
//! references, choosing the engine that validates.

use std::path::{Path, PathBuf};

use anyhow::Result;

use talus::engine::choice::{self, CpuDevices};
use talus::scenario::{LoadOptions, Scenario};
use talus::validate::EngineSetup;

use crate::EngineChoice;

mod bench;
mod case;
mod check;
mod devices;
mod reference;
mod report;
mod run;
mod sensitivity;
mod validate;

pub(crate) use bench::bench;
pub(crate) use case::{case_new, thresholds_suggest};
pub(crate) use check::check;
pub(crate) use devices::devices;
pub(crate) use reference::{export, reference, ReferenceRun};
pub(crate) use report::report;
pub(crate) use run::{run, Start};
pub(crate) use sensitivity::sensitivity;
pub(crate) use validate::validate;

fn load(path: &Path, force: bool) -> Result<Scenario> {
    Ok(Scenario::load(
        path,
        LoadOptions {
            force_dt: force,
            ..LoadOptions::default()
        },
    )?)
}

/// The folder of the stored references, looked up in this order:
/// `--references DIR`, then `$TALUS_REFERENCES`, then `./reference/`
/// (never a path fixed when talus was built: a binary copied elsewhere
/// must not compare with its build tree's files).
fn reference_folder(given: Option<PathBuf>) -> Result<(PathBuf, &'static str)> {
    let how = if given.is_some() {
        "--references"
    } else if std::env::var_os("TALUS_REFERENCES").is_some() {
        "TALUS_REFERENCES"
    } else {
        "the current folder's reference/"
    };
    let folder = case::references_dir(given.as_deref());
    if !folder.join("thresholds.toml").is_file() {
        anyhow::bail!(
            "{}: no thresholds.toml there (the references are looked up from --references, then $TALUS_REFERENCES, then ./reference/; this one came from {how}) (fix: run in the talus checkout, or give --references DIR)",
            folder.display()
        );
    }
    let folder = std::fs::canonicalize(&folder).map_err(|e| talus::error::Error::io(&folder, e))?;
    Ok((folder, how))
}

/// The engine that runs the cases: the CPU, a GPU, or a GPU where one is
/// found (else the CPU; a CPU device such as lavapipe is passed over: a
/// correctness device, slower than the CPU engine at an ensemble's dozens
/// of runs).
fn engine_setup(choice: EngineChoice, threads: Option<usize>) -> Result<EngineSetup> {
    Ok(match choice::choose(choice.into(), CpuDevices::PassOver)? {
        choice::Chosen::Cpu => EngineSetup::Cpu {
            threads: threads.unwrap_or(0),
        },
        // validate opens a context of its own for each case.
        choice::Chosen::Gpu(_) => EngineSetup::Gpu,
    })
}
