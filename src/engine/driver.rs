//! The run loop shared by every engine: applies wall events at their step,
//! samples the series, checks each sample for numerical safety, takes
//! snapshots and trajectories, writes checkpoints, reports progress.

use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::safety::{self, Limits};
use super::Engine;
use crate::error::{Error, Result};
use crate::record::{RunRecord, Sample, Snapshot, TrajectoryPoint};
use crate::scenario::Scenario;

/// The loop's progress at a step whose events, sample and snapshot are
/// done (what a checkpoint holds besides the engine).
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Progress {
    pub step: u64,
    pub walls_enabled: Vec<bool>,
    pub samples: Vec<Sample>,
    pub snapshots: Vec<Snapshot>,
    pub trajectories: Vec<TrajectoryPoint>,
    /// Wall time spent before this (resumed) part of the run.
    pub wall_time_s: f64,
}

/// Hooks of a run beyond the loop itself.
pub struct Hooks<'a> {
    /// Called at every sample with the step.
    pub progress: &'a mut dyn FnMut(u64),
    /// Every this many samples (0: never), `checkpoint` is called with the
    /// progress and the engine, before the engine steps on.
    pub checkpoint_every_samples: u64,
    pub checkpoint: &'a mut dyn FnMut(&Progress, &mut dyn Engine) -> Result<()>,
}

/// Runs `scenario` on `engine` to the end; `progress(step)` is called at
/// every sample.
pub fn run(
    scenario: &Scenario,
    engine: &mut dyn Engine,
    mut progress: impl FnMut(u64),
) -> Result<RunRecord> {
    let hooks = Hooks {
        progress: &mut progress,
        checkpoint_every_samples: 0,
        checkpoint: &mut |_, _| Ok(()),
    };
    run_from(scenario, engine, None, hooks)
}

/// Runs from the start, or from `resumed` (whose state `engine` holds).
pub fn run_from(
    scenario: &Scenario,
    engine: &mut dyn Engine,
    resumed: Option<Progress>,
    hooks: Hooks,
) -> Result<RunRecord> {
    let started = Instant::now();
    let dt = scenario.run.dt_s;
    let every = scenario.output.sample_every_steps;
    let limits = Limits::of(scenario);
    let fresh = resumed.is_none();
    let mut p = resumed.unwrap_or_else(|| Progress {
        step: 0,
        walls_enabled: scenario.walls.iter().map(|w| w.enabled).collect(),
        ..Progress::default()
    });
    let elapsed = |p: &Progress| p.wall_time_s + started.elapsed().as_secs_f64();
    // A resumed run's step has been observed already; it only steps on.
    let mut observe_now = fresh;
    loop {
        let step = p.step;
        if observe_now {
            for e in scenario.events.iter().filter(|e| e.step == step) {
                for &w in &e.wall_indices {
                    engine.set_wall_enabled(w, e.enabled);
                    p.walls_enabled[w] = e.enabled;
                }
            }
            if step.is_multiple_of(every) || step == scenario.run.steps {
                let sample = engine.sample()?;
                p.samples.push(sample);
                if !scenario.output.trajectory_ids.is_empty() {
                    for (id, sphere) in engine.spheres()? {
                        if scenario.output.trajectory_ids.contains(&id) {
                            p.trajectories.push(TrajectoryPoint {
                                t_s: step as f64 * dt,
                                id,
                                sphere,
                            });
                        }
                    }
                }
                let found =
                    safety::inspect(scenario, &limits, engine, step, &sample, &p.walls_enabled)?;
                if let Some(violation) = found {
                    let record = finish(engine, p.clone(), dt, elapsed(&p))?;
                    return Err(Error::Unstable {
                        violation,
                        record: Box::new(record),
                    });
                }
                (hooks.progress)(step);
            }
            if scenario.output.snapshot_steps.contains(&step) {
                p.snapshots.push(Snapshot {
                    step,
                    t_s: step as f64 * dt,
                    spheres: engine.spheres()?,
                });
            }
            let k = hooks.checkpoint_every_samples;
            let at_sample = step < scenario.run.steps && step.is_multiple_of(every);
            // A stop asked for (Ctrl-C, SIGTERM) is taken at a sample, where
            // a checkpoint resumes exactly, as it would have been written.
            let stop = at_sample && crate::interrupt::requested();
            if at_sample && k > 0 && ((p.samples.len() as u64 - 1).is_multiple_of(k) || stop) {
                let mut saved = p.clone();
                saved.wall_time_s = elapsed(&p);
                (hooks.checkpoint)(&saved, engine)?;
            }
            if stop {
                return Err(Error::Interrupted {
                    what: format!(
                        "stopped at step {step} of {} (t = {:.6} s){}",
                        scenario.run.steps,
                        step as f64 * dt,
                        if k > 0 { ", a checkpoint written" } else { "" }
                    ),
                    fix: if k > 0 {
                        "`talus run --resume DIR` continues the run from there".into()
                    } else {
                        "run it again (checkpoints were off)".into()
                    },
                });
            }
        }
        observe_now = true;
        if step == scenario.run.steps {
            break;
        }
        engine.step()?;
        p.step += 1;
    }
    let wall = elapsed(&p);
    finish(engine, p, dt, wall)
}

fn finish(engine: &mut dyn Engine, p: Progress, dt_s: f64, wall_time_s: f64) -> Result<RunRecord> {
    Ok(RunRecord {
        engine: engine.name(),
        device: engine.device(),
        final_state: Snapshot {
            step: p.step,
            t_s: p.step as f64 * dt_s,
            spheres: engine.spheres()?,
        },
        samples: p.samples,
        snapshots: p.snapshots,
        trajectories: p.trajectories,
        steps: p.step,
        wall_time_s,
    })
}
