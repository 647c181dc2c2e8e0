//! Where the suite's impacts run: a talus engine, a reference code's
//! stored runs, or nowhere (collecting the impacts a run needs).

use std::cell::RefCell;

use super::impact::{Impact, Outcome, LAWS};
use super::references::Outcomes;
use crate::engine::choice::{self, Chosen};
use crate::engine::driver;
use crate::engine::gpu::context::GpuContext;
use crate::error::{Error, Result};
use crate::record::RunRecord;
use crate::refcodes::Code;
use crate::scenario::Scenario;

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
            Runner::Cpu(pool) => run_talus(impact, |scenario| {
                pool.install(|| {
                    let mut e = choice::open(Chosen::Cpu, scenario)?;
                    driver::run(scenario, e.as_mut(), &|_| {})
                })
            }),
            Runner::Gpu(ctx) => run_talus(impact, |scenario| {
                let mut e = choice::open(Chosen::Gpu((**ctx).clone()), scenario)?;
                driver::run(scenario, e.as_mut(), &|_| {})
            }),
            Runner::Stored(code, outcomes) => outcomes.get(*code, impact),
            Runner::Collect(impacts) => {
                impacts.borrow_mut().push(impact.clone());
                Ok(Outcome::not_run())
            }
        }
    }
}

/// The impact's scenario in a temporary folder, run by `run`, measured.
fn run_talus(impact: &Impact, run: impl FnOnce(&Scenario) -> Result<RunRecord>) -> Result<Outcome> {
    let dir = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir().as_path(), e))?;
    let scenario = impact.scenario_in(dir.path())?;
    let record = run(&scenario)?;
    impact.outcome(&scenario, &record)
}
