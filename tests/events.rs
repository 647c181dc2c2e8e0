//! Wall events (the hopper's gate, switched off at its time) on the CPU and
//! GPU engines, and a run resumed from a checkpoint taken before the event.
//! The scene is the tiny orifice case (tests/common): 20 spheres thrown at
//! 2 m/s onto a plate with a 6 mm hole, two of them over the hole; here a
//! solid gate lies on the plate. They reach it after about 1.7 ms.

mod common;

use talus::engine::checkpoint::EngineState;
use talus::engine::cpu::CpuEngine;
use talus::engine::driver::{self, Hooks, Progress};
use talus::engine::Engine;
use talus::record::RunRecord;
use talus::scenario::Scenario;

const GATE: &str = "[[walls]]\nname = \"gate\"\n[walls.shape]\nkind = \"plane\"\npoint_m = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n";

/// The orifice case with the gate, opened at `open_s` (after the run's end:
/// never).
fn gated(dir: &std::path::Path, open_s: Option<f64>) -> Scenario {
    let path = common::orifice_tiny(dir);
    let mut text = std::fs::read_to_string(&path).unwrap();
    let at = text.find("[discharge]").unwrap();
    let mut walls = GATE.to_string();
    if let Some(t) = open_s {
        walls += &format!("[[events]]\nt_s = {t}\nwall = \"gate\"\nenabled = false\n");
    }
    text.insert_str(at, &walls);
    std::fs::write(&path, text).unwrap();
    common::load(&path)
}

fn engines(s: &Scenario) -> Vec<(&'static str, Box<dyn Engine>)> {
    let mut all: Vec<(&'static str, Box<dyn Engine>)> =
        vec![("cpu", Box::new(CpuEngine::new(s).unwrap()))];
    if let Some(gpu) = common::gpu_engine(s) {
        all.push(("gpu", Box::new(gpu)));
    }
    all
}

fn run(s: &Scenario, engine: &mut dyn Engine) -> RunRecord {
    driver::run(s, engine, |_| {}).unwrap_or_else(|e| panic!("{e}"))
}

fn discharged_at(record: &RunRecord, t_s: f64) -> f64 {
    record
        .samples
        .iter()
        .rev()
        .find(|x| x.t_s <= t_s + 1e-12)
        .unwrap()
        .discharged_kg
}

/// Closed, the gate holds all 20 (nothing discharged at the end); opened at
/// 1 ms, before any sphere reaches it, the two over the hole fall through
/// as without a gate, and nothing had left before the event.
#[test]
fn a_gate_holds_the_spheres_until_its_event_switches_it_off() {
    let dir = tempfile::tempdir().unwrap();
    let closed = gated(dir.path(), None);
    let open_dir = tempfile::tempdir().unwrap();
    let opened = gated(open_dir.path(), Some(0.001));
    let sphere_kg = talus::scenario::sphere_mass_kg(0.0015, 2500.0);
    for ((name, mut a), (_, mut b)) in engines(&closed).into_iter().zip(engines(&opened)) {
        let held = run(&closed, a.as_mut());
        assert_eq!(held.final_state.spheres.len(), 20, "{name}: the gate holds");
        assert_eq!(discharged_at(&held, 1.0), 0.0, "{name}");
        let fell = run(&opened, b.as_mut());
        assert_eq!(
            fell.final_state.spheres.len(),
            18,
            "{name}: two fall through"
        );
        assert_eq!(
            discharged_at(&fell, 0.001),
            0.0,
            "{name}: none before the event"
        );
        let out = discharged_at(&fell, 1.0);
        assert!(
            // The GPU sums its masses in f32.
            (out / (2.0 * sphere_kg) - 1.0).abs() < 1e-6,
            "{name}: {out} kg discharged, two spheres are {} kg",
            2.0 * sphere_kg
        );
    }
}

/// The gate opened at 1 ms: a run checkpointed at 0.5 ms (before the
/// event) and resumed in a fresh engine ends as the uninterrupted run, the
/// event included (two spheres fall through: a resume that lost the event
/// would hold them), bit for bit on the CPU, within 1e-9 m on the GPU.
#[test]
fn a_run_resumed_before_a_wall_event_applies_it_as_the_whole_run() {
    let dir = tempfile::tempdir().unwrap();
    let s = gated(dir.path(), Some(0.001));
    let at_step = (0.0005 / s.run.dt_s).round() as u64;
    for (name, mut engine) in engines(&s) {
        let whole = run(&s, engine.as_mut());
        assert_eq!(
            whole.final_state.spheres.len(),
            18,
            "{name}: two fall through"
        );
        // The same run, saving the engine and the loop's progress at 0.5 ms.
        let mut fresh = engines(&s).into_iter().find(|(n, _)| *n == name).unwrap().1;
        let mut saved: Option<(Progress, EngineState)> = None;
        let mut progress = |_| {};
        let mut keep = |p: &Progress, e: &mut dyn Engine| {
            if p.step == at_step {
                saved = Some((p.clone(), e.save_state()?));
            }
            Ok(())
        };
        let hooks = Hooks {
            progress: &mut progress,
            checkpoint_every_samples: 1,
            checkpoint: &mut keep,
        };
        driver::run_from(&s, fresh.as_mut(), None, hooks).unwrap();
        let (progress_at, state) = saved.expect("a checkpoint at 0.5 ms");
        assert!(
            progress_at.walls_enabled.iter().all(|&on| on),
            "{name}: the gate still closed"
        );
        let mut resumed_engine = engines(&s).into_iter().find(|(n, _)| *n == name).unwrap().1;
        resumed_engine.restore_state(&state).unwrap();
        let hooks = Hooks {
            progress: &mut |_| {},
            checkpoint_every_samples: 0,
            checkpoint: &mut |_, _| Ok(()),
        };
        let resumed =
            driver::run_from(&s, resumed_engine.as_mut(), Some(progress_at), hooks).unwrap();
        assert_eq!(
            resumed.final_state.spheres.len(),
            whole.final_state.spheres.len(),
            "{name}: the same spheres left"
        );
        for ((i, a), (j, b)) in resumed
            .final_state
            .spheres
            .iter()
            .zip(&whole.final_state.spheres)
        {
            assert_eq!(i, j);
            let d = (a.position_m - b.position_m).norm();
            let bound = if name == "cpu" { 0.0 } else { 1e-9 };
            assert!(
                d <= bound,
                "{name}: sphere {i} {d:e} m from the whole run's"
            );
        }
        assert_eq!(
            discharged_at(&resumed, 1.0),
            discharged_at(&whole, 1.0),
            "{name}: the same mass discharged"
        );
        assert_eq!(resumed.samples.len(), whole.samples.len(), "{name}");
    }
}
