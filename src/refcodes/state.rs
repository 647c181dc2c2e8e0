//! The states a reference code dumped, and their conversion into a talus
//! `RunRecord` (series, snapshots, trajectories, final state).

use crate::engine::cpu::CpuEngine;
use crate::error::{Error, InputError, Result};
use crate::physics::sphere::Sphere;
use crate::record::{RunRecord, Snapshot, TrajectoryPoint};
use crate::scenario::{escape, Scenario};
use std::path::Path;

/// Every sphere present at one dumped step, by talus id.
#[derive(Debug, Clone, PartialEq)]
pub struct StateDump {
    pub step: u64,
    pub spheres: Vec<(usize, Sphere)>,
}

/// Checks that the dumps are exactly the steps the scenario samples (a
/// truncated run is refused, naming the file), then computes every row of
/// the series from them.
pub fn record_from_states(
    scenario: &Scenario,
    dumps: Vec<StateDump>,
    dump_file: &Path,
    engine: &str,
    device: &str,
    wall_time_s: f64,
) -> Result<RunRecord> {
    let every = scenario.output.sample_every_steps;
    let expected: Vec<u64> = (0..=scenario.run.steps).step_by(every as usize).collect();
    let got: Vec<u64> = dumps.iter().map(|d| d.step).collect();
    if got != expected {
        let missing = expected.iter().find(|s| !got.contains(s));
        return Err(Error::Input(InputError::new(
            dump_file,
            crate::error::Location::File,
            format!(
                "holds {} dumped steps ({} .. {}), expected {} (0 .. {} every {every}){}",
                got.len(),
                got.first().copied().unwrap_or(0),
                got.last().copied().unwrap_or(0),
                expected.len(),
                scenario.run.steps,
                missing.map_or(String::new(), |s| format!("; step {s} is missing")),
            ),
            "the run was cut short or its output truncated: run `talus reference` again",
        )));
    }
    // As talus, snapshots hold no sphere that is gone (below the removal
    // plane or out of the domain), whenever the code itself deletes it. The
    // series counts them from the raw dump (discharged or lost).
    let present = |spheres: &[(usize, Sphere)]| -> Vec<(usize, Sphere)> {
        spheres
            .iter()
            .filter(|(_, s)| escape(&scenario.domain, scenario.discharge, &s.position_m).is_none())
            .copied()
            .collect()
    };
    let dt = scenario.run.dt_s;
    let mut enabled: Vec<bool> = scenario.walls.iter().map(|w| w.enabled).collect();
    let mut events = scenario.events.iter().peekable();
    let mut samples = Vec::with_capacity(dumps.len());
    let mut snapshots = Vec::new();
    let mut trajectories = Vec::new();
    for d in &dumps {
        // As the talus run loop: an event at step s acts on the state at s.
        while let Some(e) = events.next_if(|e| e.step <= d.step) {
            for &w in &e.wall_indices {
                enabled[w] = e.enabled;
            }
        }
        samples.push(CpuEngine::sample_of_state(
            scenario, d.step, &d.spheres, &enabled,
        )?);
        let t_s = d.step as f64 * dt;
        for &(id, sphere) in &d.spheres {
            if scenario.output.trajectory_ids.contains(&id) {
                trajectories.push(TrajectoryPoint { t_s, id, sphere });
            }
        }
        if scenario.output.snapshot_steps.contains(&d.step) {
            snapshots.push(Snapshot {
                step: d.step,
                t_s,
                spheres: present(&d.spheres),
            });
        }
    }
    let last = dumps.last().expect("at least step 0 is dumped");
    Ok(RunRecord {
        engine: engine.to_string(),
        device: device.to_string(),
        samples,
        snapshots,
        final_state: Snapshot {
            step: last.step,
            t_s: last.step as f64 * dt,
            spheres: present(&last.spheres),
        },
        trajectories,
        steps: scenario.run.steps,
        wall_time_s,
    })
}

/// Checks a dumped id against the scenario (`line` is 1-based).
pub fn check_id(file: &Path, line: u64, id: i64, n: usize) -> Result<usize> {
    if id < 0 || id as usize >= n {
        return Err(Error::Input(InputError::line(
            file,
            line,
            format!("sphere id {id} is not one of the scenario's {n} spheres"),
            "the dump belongs to another setup: export and run it again",
        )));
    }
    Ok(id as usize)
}
