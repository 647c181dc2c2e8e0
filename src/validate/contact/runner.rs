//! Where the suite's impacts run: a talus engine, a reference code's
//! stored runs, or nowhere (collecting the impacts a run needs).

use std::cell::RefCell;
use std::path::Path;

use super::impact::{Impact, Outcome, LAWS};
use super::references::Outcomes;
use crate::engine::choice::{self, Chosen};
use crate::engine::driver;
use crate::engine::gpu::context::GpuContext;
use crate::error::{Error, Result};
use crate::record::RunRecord;
use crate::refcodes::Code;
use crate::scenario::{LoadOptions, Scenario};

/// The CPU engine on a worker pool, or GPU engines on one device (a
/// context per impact would cost more than the impact); or, for the
/// reference codes, their stored outcomes (`references`), or nowhere:
/// `Collect` lists the impacts a suite run needs, each answered with a
/// NaN outcome, so that `talus reference --suite contact` can run them in
/// LIGGGHTS and YADE.
pub enum Runner {
    Cpu(rayon::ThreadPool),
    Gpu(Box<GpuContext>),
    Stored(Code, Outcomes),
    Collect(RefCell<Vec<Impact>>),
}

impl Runner {
    /// The tangential laws a test runs its impacts under: both of talus's;
    /// a reference code has its own, so one pass.
    pub fn laws(&self) -> &'static [&'static str] {
        match self {
            Runner::Cpu(_) | Runner::Gpu(_) => &LAWS,
            Runner::Stored(..) | Runner::Collect(_) => &["liggghts"],
        }
    }

    /// Runs `impact` (a reference code: its stored outcome, NaN where the
    /// code cannot express it).
    pub fn run(&self, impact: &Impact) -> Result<Outcome> {
        match self {
            Runner::Cpu(_) | Runner::Gpu(_) => {
                let (scenario, record) =
                    in_temp_dir(|dir| impact.scenario_in(dir), |s| self.run_engine(s))?;
                impact.outcome(&scenario, &record)
            }
            Runner::Stored(code, outcomes) => outcomes.get(*code, impact),
            Runner::Collect(impacts) => {
                impacts.borrow_mut().push(impact.clone());
                Ok(Outcome::not_run())
            }
        }
    }

    /// Runs a scenario that is not an impact (the MFiX cases), given as its
    /// text and its spheres file, on a talus engine: the scenario as loaded
    /// and its record. None where no engine runs: a reference code's stored
    /// runs and the collecting runner hold impacts only.
    pub fn run_scenario(
        &self,
        text: &str,
        spheres_csv: &str,
    ) -> Result<Option<(Scenario, RunRecord)>> {
        if matches!(self, Runner::Stored(..) | Runner::Collect(_)) {
            return Ok(None);
        }
        let load = |dir: &Path| -> Result<Scenario> {
            let csv = dir.join("spheres.csv");
            std::fs::write(&csv, spheres_csv).map_err(|e| Error::io(&csv, e))?;
            let path = dir.join("scenario.toml");
            std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
            Ok(Scenario::load(&path, LoadOptions::default())?)
        };
        Ok(Some(in_temp_dir(load, |s| self.run_engine(s))?))
    }

    /// `scenario` on this runner's talus engine: the CPU engine on its
    /// pool, or a GPU engine on the shared device.
    fn run_engine(&self, scenario: &Scenario) -> Result<RunRecord> {
        match self {
            Runner::Cpu(pool) => pool.install(|| {
                let mut e = choice::open(Chosen::Cpu, scenario)?;
                driver::run(scenario, e.as_mut(), &|_| {})
            }),
            Runner::Gpu(ctx) => {
                let mut e = choice::open(Chosen::Gpu((**ctx).clone()), scenario)?;
                driver::run(scenario, e.as_mut(), &|_| {})
            }
            Runner::Stored(..) | Runner::Collect(_) => {
                unreachable!("run_engine is called for talus engines only")
            }
        }
    }
}

/// A scenario written into a temporary folder by `load`, run by `run`.
fn in_temp_dir(
    load: impl FnOnce(&Path) -> Result<Scenario>,
    run: impl FnOnce(&Scenario) -> Result<RunRecord>,
) -> Result<(Scenario, RunRecord)> {
    let dir = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir().as_path(), e))?;
    let scenario = load(dir.path())?;
    let record = run(&scenario)?;
    Ok((scenario, record))
}
