//! The run loop shared by every engine: applies wall events at their step,
//! samples the series, takes snapshots and trajectories, reports progress.

use std::time::Instant;

use super::{Engine, Sample};
use crate::error::Result;
use crate::scenario::Scenario;
use crate::spheres::Sphere;

/// One sphere's state at one sample time (trajectories.csv).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryPoint {
    pub t_s: f64,
    pub id: usize,
    pub sphere: Sphere,
}

/// The state of all spheres at a time.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    pub step: u64,
    pub t_s: f64,
    pub spheres: Vec<(usize, Sphere)>,
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub engine: String,
    pub device: String,
    pub samples: Vec<Sample>,
    pub snapshots: Vec<Snapshot>,
    pub final_state: Snapshot,
    pub trajectories: Vec<TrajectoryPoint>,
    pub steps: u64,
    pub wall_time_s: f64,
}

/// Runs `scenario` on `engine` to the end; `progress(step)` is called at
/// every sample.
pub fn run(
    scenario: &Scenario,
    engine: &mut dyn Engine,
    mut progress: impl FnMut(u64),
) -> Result<RunRecord> {
    let started = Instant::now();
    let dt = scenario.run.dt_s;
    let every = scenario.output.sample_every_steps;
    let mut samples = Vec::new();
    let mut snapshots = Vec::new();
    let mut trajectories = Vec::new();
    let mut events = scenario.events.iter().peekable();

    let mut observe =
        |engine: &mut dyn Engine, step: u64, trajectories: &mut Vec<_>| -> Result<()> {
            samples.push(engine.sample()?);
            if !scenario.output.trajectory_ids.is_empty() {
                let t_s = step as f64 * dt;
                for (id, sphere) in engine.spheres()? {
                    if scenario.output.trajectory_ids.contains(&id) {
                        trajectories.push(TrajectoryPoint { t_s, id, sphere });
                    }
                }
            }
            Ok(())
        };

    for step in 0..=scenario.run.steps {
        while let Some(e) = events.next_if(|e| e.step <= step) {
            for &w in &e.wall_indices {
                engine.set_wall_enabled(w, e.enabled);
            }
        }
        if step % every == 0 || step == scenario.run.steps {
            observe(engine, step, &mut trajectories)?;
            progress(step);
        }
        if scenario.output.snapshot_steps.contains(&step) {
            snapshots.push(Snapshot {
                step,
                t_s: step as f64 * dt,
                spheres: engine.spheres()?,
            });
        }
        if step < scenario.run.steps {
            engine.step()?;
        }
    }
    let steps = scenario.run.steps;
    Ok(RunRecord {
        engine: engine.name(),
        device: engine.device(),
        samples,
        snapshots,
        final_state: Snapshot {
            step: steps,
            t_s: steps as f64 * dt,
            spheres: engine.spheres()?,
        },
        trajectories,
        steps,
        wall_time_s: started.elapsed().as_secs_f64(),
    })
}
