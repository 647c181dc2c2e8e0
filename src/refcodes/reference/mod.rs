//! Stored references: running a reference code on a scenario
//! (`talus reference`), the files kept in `reference/<case>/<code>/`, and
//! reading them back, refusing any that is stale (made from another scenario
//! or other initial spheres) or malformed.
//!
//! Kept files: `series.csv` (talus's columns), `final.csv` (sphere CSV with
//! ids), `trajectories.csv` when the scenario tracks spheres, `meta.toml`.
//!
//! A deterministic case keeps one run per code in `<case>/<code>/`. An
//! ensemble case (`realizations = K` in thresholds.toml) keeps realization
//! k in `<case>/<code>/rKK/`, with `series.csv.gz` and `final.csv.gz`
//! (gzip, the same CSV inside): K runs of every code must fit the
//! repository.
//!
//! This file holds the stored layout (`ReferenceMeta`, `Storage`, the
//! folders); `run` runs a code, `store` writes its files, `load` reads a
//! reference back and refuses a stale one, `read` parses the stored files.

pub mod import;
mod load;
mod read;
mod run;
mod store;

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::Code;
use crate::error::{Error, Result};
use crate::io::sha256_hex;
use crate::output;
use crate::scenario::Scenario;

pub use load::{load, load_in, Reference};

/// Stores an imported run (`import::import`) as the case's reference.
pub fn store_imported(
    scenario: &Scenario,
    code: Code,
    storage: Storage,
    record: &crate::record::RunRecord,
    meta: &ReferenceMeta,
) -> Result<std::path::PathBuf> {
    let dir = reference_dir(scenario, code, storage);
    store::store(&dir, record, meta, storage)?;
    Ok(dir)
}
pub use read::{read_series, read_spheres_with_ids, read_trajectories};
pub use run::{locate, run_and_store, run_code};

/// Provenance of a stored reference (`meta.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceMeta {
    pub code: String,
    pub version: String,
    pub command: String,
    /// UTC, RFC 3339.
    pub date: String,
    pub wall_time_s: f64,
    /// Time in the time-stepping loop alone (LIGGGHTS' "Loop time", YADE's
    /// O.run), without start-up and input: what `talus bench` compares.
    #[serde(default)]
    pub loop_time_s: Option<f64>,
    pub steps: u64,
    pub dt_s: f64,
    pub spheres: usize,
    pub scenario_sha256: String,
    pub initial_csv_sha256: String,
    /// SHA-256 of the two hashes above: what staleness is judged by.
    pub setup_sha256: String,
    pub talus_version: String,
    /// SHA-256 of each stored file (series.csv, final.csv, and
    /// trajectories.csv when kept), so a file that `talus reference` did
    /// not write (e.g. a talus run's, into this folder) is refused.
    #[serde(default)]
    pub files_sha256: std::collections::BTreeMap<String, String>,
    /// Which realization of the case's setup this run is (see
    /// `scenario::realization`).
    #[serde(default)]
    pub realization: u32,
    /// Where a run made elsewhere (`--import`) ran, on how many ranks or
    /// threads, and the job folder it was read from.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub host: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ranks: Option<usize>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub imported_from: Option<String>,
}

impl ReferenceMeta {
    /// The provenance of a run of `code` on `scenario` (`files_sha256` is
    /// filled by `store`, from the files as written; `host`, `ranks` and
    /// `imported_from` by an import).
    pub(super) fn of_run(
        scenario: &Scenario,
        code: Code,
        version: String,
        command: String,
        finished: std::time::SystemTime,
        wall_time_s: f64,
        loop_time_s: Option<f64>,
    ) -> ReferenceMeta {
        let (scenario_sha256, initial_csv_sha256, setup) = setup_sha256(scenario);
        ReferenceMeta {
            code: code.name().to_string(),
            version,
            command,
            date: humantime::format_rfc3339_seconds(finished).to_string(),
            wall_time_s,
            loop_time_s,
            steps: scenario.run.steps,
            dt_s: scenario.run.dt_s,
            spheres: scenario.spheres.len(),
            scenario_sha256,
            initial_csv_sha256,
            setup_sha256: setup,
            talus_version: env!("CARGO_PKG_VERSION").to_string(),
            files_sha256: Default::default(),
            realization: scenario.realization,
            host: None,
            ranks: None,
            imported_from: None,
        }
    }
}

/// LIGGGHTS' time in its time-stepping loops: the sum of its log's "Loop
/// time of T on P procs for K steps" lines (one per `run` command).
pub(super) fn liggghts_loop_time_s(log: &str) -> Option<f64> {
    let times: Vec<f64> = log
        .lines()
        .filter_map(|l| {
            l.strip_prefix("Loop time of ")?
                .split_whitespace()
                .next()?
                .parse()
                .ok()
        })
        .collect();
    (!times.is_empty()).then(|| times.iter().sum())
}

/// How a case's references are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// One run per code, plain CSV, in `<case>/<code>/`.
    Single,
    /// Realization k in `<case>/<code>/rKK/`, gzip-compressed CSV.
    Ensemble,
}

impl Storage {
    pub fn of(realizations: u32) -> Storage {
        if realizations > 1 {
            Storage::Ensemble
        } else {
            Storage::Single
        }
    }

    /// The stored name of `series.csv` or `final.csv`.
    fn file_name(self, csv: &str) -> String {
        match self {
            Storage::Single => csv.to_string(),
            Storage::Ensemble => format!("{csv}.gz"),
        }
    }
}

/// The files a stored reference must list with their hashes (before the
/// storage's compression suffix).
const REQUIRED_FILES: [&str; 2] = ["series.csv", "final.csv"];

/// The fingerprint of a scenario and the spheres it starts from.
pub fn setup_sha256(scenario: &Scenario) -> (String, String, String) {
    let initial = sha256_hex(&output::initial_csv_bytes(scenario));
    let setup = sha256_hex(format!("{}\n{initial}\n", scenario.file_sha256).as_bytes());
    (scenario.file_sha256.clone(), initial, setup)
}

/// `reference/<case>/<code>/` for a scenario at `reference/<case>/scenario.toml`
/// (and `.../<code>/rKK/` for realization k of an ensemble).
pub fn reference_dir(scenario: &Scenario, code: Code, storage: Storage) -> PathBuf {
    let dir = code_dir(scenario, code);
    match storage {
        Storage::Single => dir,
        Storage::Ensemble => dir.join(crate::scenario::realization::folder_name(
            scenario.realization,
        )),
    }
}

/// `reference/<case>/<code>/`.
pub fn code_dir(scenario: &Scenario, code: Code) -> PathBuf {
    scenario
        .path
        .parent()
        .unwrap_or(Path::new("."))
        .join(code.name())
}

/// After every realization of an ensemble was stored: removes what a
/// different design left in `<case>/<code>/` (the files of a single run,
/// realizations from K on), so the folder holds exactly the K runs.
pub fn prune_ensemble(scenario: &Scenario, code: Code, realizations: u32) -> Result<Vec<PathBuf>> {
    let dir = code_dir(scenario, code);
    let mut removed = Vec::new();
    for name in ["meta.toml", "series.csv", "final.csv", "trajectories.csv"] {
        let file = dir.join(name);
        if file.is_file() {
            std::fs::remove_file(&file).map_err(|e| Error::io(&file, e))?;
            removed.push(file);
        }
    }
    for k in realizations..crate::scenario::realization::MAX_REALIZATIONS {
        let folder = dir.join(crate::scenario::realization::folder_name(k));
        if folder.join("meta.toml").is_file() {
            std::fs::remove_dir_all(&folder).map_err(|e| Error::io(&folder, e))?;
            removed.push(folder);
        }
    }
    Ok(removed)
}
