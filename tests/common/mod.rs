//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::{Path, PathBuf};

use talus::engine::cpu::CpuEngine;
use talus::engine::driver::{self, RunRecord};
use talus::scenario::{LoadOptions, Scenario};

pub fn repo() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

pub fn reference_scenario(case: &str) -> PathBuf {
    repo().join("reference").join(case).join("scenario.toml")
}

pub fn load(path: &Path) -> Scenario {
    Scenario::load(path, LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Runs on the CPU engine inside a worker pool, as `talus run` does: called
/// from outside a pool, every parallel loop would be handed over to the pool
/// and waited for, which dominates the cost of a step for a few spheres.
pub fn run_cpu(scenario: &Scenario) -> RunRecord {
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    pool.install(|| {
        let mut engine = CpuEngine::new(scenario).unwrap_or_else(|e| panic!("{e}"));
        driver::run(scenario, &mut engine, |_| {}).unwrap_or_else(|e| panic!("{e}"))
    })
}

/// A copy of a reference scenario with some of its text replaced, written
/// into `dir` (with the reference folder's other files, e.g. sphere CSVs).
pub fn variant(case: &str, dir: &Path, replacements: &[(&str, &str)]) -> PathBuf {
    let source = reference_scenario(case);
    let mut text = std::fs::read_to_string(&source).unwrap();
    for (from, to) in replacements {
        assert!(text.contains(from), "{case}: `{from}` not in the scenario");
        text = text.replace(from, to);
    }
    for entry in std::fs::read_dir(source.parent().unwrap()).unwrap() {
        let entry = entry.unwrap();
        if entry.file_type().unwrap().is_file() {
            std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
        }
    }
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Velocity of sphere `id` at the end of a run.
pub fn final_velocity(record: &RunRecord, id: usize) -> talus::physics::Vec3 {
    let (_, sphere) = record
        .final_state
        .spheres
        .iter()
        .find(|(i, _)| *i == id)
        .unwrap();
    sphere.velocity_m_s
}
