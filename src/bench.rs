//! `talus bench`: the packing pour scaled to N spheres (footprint ∝ √N, the
//! same column), run for a fixed number of steps in each engine, timed the
//! same way: the time-stepping loop alone (talus's steps; LIGGGHTS' "Loop
//! time"; YADE's `O.run`), not start-up or input, as sphere-steps per
//! second, with memory per sphere where talus knows it, the peak resident
//! memory of talus's process during its run, and the ratio to serial
//! LIGGGHTS.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use crate::engine::cpu::CpuEngine;
use crate::engine::gpu::context::GpuContext;
use crate::engine::gpu::GpuEngine;
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::refcodes::{reference, Code};
use crate::scenario::{GridKind, LoadOptions, Scenario};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Psd {
    /// r uniform in [1.6, 2.4] mm (1 : 1.5), as packing-poly.
    Narrow,
    /// r uniform in [0.8, 3.2] mm (1 : 4): the uniform grid's hard case,
    /// its cell is the largest diameter.
    Wide,
}

impl Psd {
    fn radii_m(self) -> (f64, f64) {
        match self {
            Psd::Narrow => (0.0016, 0.0024),
            Psd::Wide => (0.0008, 0.0032),
        }
    }

    /// E[r³] of the uniform distribution, for the footprint at equal height.
    fn mean_cubed_radius_m3(self) -> f64 {
        let (a, b) = self.radii_m();
        (b.powi(4) - a.powi(4)) / (4.0 * (b - a))
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum BenchEngine {
    Cpu,
    Gpu,
    /// Serial, and again under `mpirun -np 2`.
    Liggghts,
    Yade,
}

/// The pour of packing-poly with N spheres: the insertion column of 150 mm
/// over a square footprint that holds the same solid fraction (about 0.29)
/// at any N, so the bed and its contacts per sphere are the same; `steps`
/// steps, sampled only at both ends.
pub fn scaled_packing(
    n: usize,
    psd: Psd,
    grid: GridKind,
    steps: u64,
    skin_per_max_radius: Option<f64>,
    dir: &Path,
) -> Result<PathBuf> {
    let (r_min, r_max) = psd.radii_m();
    let scale = (n as f64 / 2000.0 * psd.mean_cubed_radius_m3()
        / Psd::Narrow.mean_cubed_radius_m3())
    .sqrt();
    let half = 0.02 * scale;
    let dt = 2.0e-5;
    let text = format!(
        r#"# talus bench: packing-poly scaled to {n} spheres ({psd:?} size distribution).
name = "bench-{n}"
gravity_m_s2 = [0.0, 0.0, -9.81]
[domain]
min_m = [{lo}, {lo}, -0.001]
max_m = [{hi}, {hi}, 0.17]
[materials.standard]
density_kg_m3 = 2500.0
youngs_modulus_pa = 5.0e6
poisson_ratio = 0.3
restitution = 0.5
friction = 0.5
[particles]
material = "standard"
count = {n}
seed = 1
distribution = {{ kind = "uniform", min_m = {r_min:e}, max_m = {r_max:e} }}
[particles.insertion]
region_min_m = [{m}, {m}, 0.01]
region_max_m = [{h}, {h}, 0.16]
[[walls]]
name = "box"
[walls.shape]
kind = "box"
min_m = [{m}, {m}, 0.0]
max_m = [{h}, {h}, 0.17]
open_faces = ["+z"]
[run]
dt_s = {dt:e}
duration_s = {duration:e}
grid = "{grid}"
{skin}
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = {duration:e}
"#,
        lo = -(half + 0.001),
        hi = half + 0.001,
        m = -half,
        h = half,
        duration = steps as f64 * dt,
        grid = grid.name(),
        skin = skin_per_max_radius
            .map(|f| format!("neighbour_skin_m = {:e}", f * r_max))
            .unwrap_or_default(),
    );
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    let path = dir.join(format!("bench-{n}-{psd:?}-{}.toml", grid.name()).to_lowercase());
    std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
    Ok(path)
}

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub engine: String,
    pub n: usize,
    pub psd: Psd,
    pub grid: String,
    pub steps: u64,
    /// The fastest of `runs` timed runs (the least disturbed by whatever
    /// else the machine did), and the slowest.
    pub wall_time_s: f64,
    pub sphere_steps_per_s: f64,
    /// What talus allocates per sphere (state, history, grid); None for
    /// the reference codes.
    pub bytes_per_sphere: Option<u64>,
    /// Throughput relative to serial LIGGGHTS at the same N and PSD.
    pub ratio_to_liggghts: Option<f64>,
    /// The same relative to LIGGGHTS under `mpirun -np 2` (what two cores
    /// of the other code give: the CPU engine's yardstick).
    pub ratio_to_liggghts_np2: Option<f64>,
    /// Peak resident memory of the talus process during the run (Linux:
    /// VmHWM after resetting it); None for the reference codes.
    pub peak_rss_mb: Option<f64>,
    pub runs: u32,
    pub wall_time_slowest_s: f64,
}

/// Resets the process's peak resident set (Linux `clear_refs` 5); false
/// where that is not allowed.
fn reset_peak_rss() -> bool {
    std::fs::write("/proc/self/clear_refs", "5").is_ok()
}

/// The process's peak resident set since the last reset, in MB.
fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0 / 1e6)
}

/// Times the steps; returns wall time, bytes per sphere, peak memory and a
/// description of the device (with the neighbour-list statistics).
fn time_talus(scenario: &Scenario, engine: BenchEngine) -> Result<(f64, u64, Option<f64>, String)> {
    let measured = reset_peak_rss();
    let (wall, bytes, about) = time_engine(scenario, engine)?;
    Ok((wall, bytes, measured.then(peak_rss_mb).flatten(), about))
}

/// Steps the GPU engine takes after the timed ones, each stage timestamped
/// (`GpuEngine::profile`), at most: never more than the timed steps (a
/// large N timed over a few steps on lavapipe spent most of its run here).
const PROFILED_STEPS: u32 = 100;

fn time_engine(scenario: &Scenario, engine: BenchEngine) -> Result<(f64, u64, String)> {
    fn steps(e: &mut dyn Engine, n: u64) -> Result<f64> {
        let started = Instant::now();
        for _ in 0..n {
            e.step()?;
        }
        // The GPU works asynchronously: a sample waits for every step.
        e.sample()?;
        Ok(started.elapsed().as_secs_f64())
    }
    Ok(match engine {
        BenchEngine::Cpu => {
            let mut e = CpuEngine::new(scenario)?;
            let wall = steps(&mut e, scenario.run.steps)?;
            let (builds, listed) = e.neighbour_stats();
            let about = format!(
                "{}; skin {:e} m: {builds} neighbour-list builds, {listed:.1} listed partners per sphere",
                e.device(),
                scenario.run.neighbour_skin_m
            );
            (wall, CpuEngine::bytes_per_sphere(scenario) as u64, about)
        }
        _ => {
            let ctx = GpuContext::new()?;
            let mut e = GpuEngine::new(ctx, scenario)?;
            // One step before the timed ones: a driver may compile a
            // pipeline at its first dispatch rather than at its creation
            // (lavapipe from Mesa 25 does: on a cold shader cache that was
            // 5 of the 5.8 s a 500-step run at N = 8000 took), and the
            // timed steps are to measure the steps. LIGGGHTS' loop time
            // likewise leaves out its setup.
            e.step()?;
            e.sample()?;
            let wall = steps(&mut e, scenario.run.steps)?;
            let builds = e.neighbour_builds()?;
            // After the timed steps: where a step's device time goes.
            let profiled = scenario.run.steps.clamp(1, PROFILED_STEPS as u64) as u32;
            let profile = match e.profile(profiled)? {
                Some(p) => {
                    let stages: Vec<String> = p
                        .stages
                        .iter()
                        .map(|(name, s)| format!("{name} {:.3} ms", s * 1e3))
                        .collect();
                    // The timestamps' own check: their sum against a timed
                    // step (on lavapipe it has read from 36 to 124 %: see
                    // docs/cost-model.md).
                    let staged_s: f64 = p.stages.iter().map(|(_, s)| s).sum();
                    let step_s = wall / scenario.run.steps.max(1) as f64;
                    format!(
                        "; device time per step over {} more steps, each stage its own pass: {} (together {:.0} % of a timed step)",
                        p.steps,
                        stages.join(", "),
                        100.0 * staged_s / step_s
                    )
                }
                None => "; no device timestamps".to_string(),
            };
            let about = format!(
                "{}; {builds} neighbour-list builds; row tables in {} buffer(s) each{profile}",
                e.device(),
                e.row_chunks()
            );
            let bytes = GpuEngine::bytes_per_sphere(scenario, e.keeps_state_texels());
            (wall, bytes, about)
        }
    })
}

/// What to run: every engine on every (N, PSD, grid).
#[derive(Debug, Clone)]
pub struct BenchPlan {
    pub engines: Vec<BenchEngine>,
    pub sizes: Vec<usize>,
    pub psds: Vec<Psd>,
    pub grids: Vec<GridKind>,
    pub steps: u64,
    /// The CPU engine's Verlet skin as a fraction of the largest radius
    /// (None: the scenario default).
    pub skin_per_max_radius: Option<f64>,
    /// Timed runs of each engine, taken in turn (every engine once, then
    /// again), so that a slow spell of the machine does not fall on one
    /// engine alone; rows give the fastest and the slowest.
    pub repeat: u32,
}

/// One timed run: engine name, wall time, bytes per sphere and peak memory
/// (talus's engines only).
struct TimedRun {
    engine: String,
    wall_time_s: f64,
    bytes_per_sphere: Option<u64>,
    peak_rss_mb: Option<f64>,
}

/// Times `engine` once on the scenario (LIGGGHTS twice: serial and
/// `-np 2`). The reference codes do not have talus's grids: they run with
/// the first grid's scenario only.
fn time_once(
    engine: BenchEngine,
    scenario: &Scenario,
    first_grid: bool,
    log: &(dyn Fn(&str) + Sync),
) -> Result<Vec<TimedRun>> {
    let reference_run = |name: &str, code: Code, np: usize| -> Result<TimedRun> {
        let (_, meta) = reference::run_code(scenario, code, np, &|_| {})?;
        Ok(TimedRun {
            engine: name.to_string(),
            wall_time_s: meta.loop_time_s.unwrap_or(meta.wall_time_s),
            bytes_per_sphere: None,
            peak_rss_mb: None,
        })
    };
    Ok(match engine {
        BenchEngine::Cpu | BenchEngine::Gpu => {
            let (wall, bytes, peak, device) = time_talus(scenario, engine)?;
            let name = if engine == BenchEngine::Cpu {
                "cpu"
            } else {
                "gpu"
            };
            log(&format!("{name} [{device}]"));
            vec![TimedRun {
                engine: name.to_string(),
                wall_time_s: wall,
                bytes_per_sphere: Some(bytes),
                peak_rss_mb: peak,
            }]
        }
        BenchEngine::Liggghts if first_grid => vec![
            reference_run("liggghts", Code::Liggghts, 1)?,
            reference_run("liggghts-np2", Code::Liggghts, 2)?,
        ],
        BenchEngine::Yade if first_grid => vec![reference_run("yade", Code::Yade, 1)?],
        _ => Vec::new(),
    })
}

/// Adds a run to its row of the group (engine and grid), keeping the
/// fastest run's time and the slowest's.
fn record(
    group: &mut Vec<BenchRow>,
    run: TimedRun,
    n: usize,
    psd: Psd,
    grid: GridKind,
    steps: u64,
) {
    let grid = if run.bytes_per_sphere.is_some() {
        grid.name()
    } else {
        "-"
    };
    let rate = n as f64 * steps as f64 / run.wall_time_s;
    let Some(row) = group
        .iter_mut()
        .find(|r| r.engine == run.engine && r.grid == grid)
    else {
        group.push(BenchRow {
            engine: run.engine,
            n,
            psd,
            grid: grid.to_string(),
            steps,
            wall_time_s: run.wall_time_s,
            sphere_steps_per_s: rate,
            bytes_per_sphere: run.bytes_per_sphere,
            ratio_to_liggghts: None,
            ratio_to_liggghts_np2: None,
            peak_rss_mb: run.peak_rss_mb,
            runs: 1,
            wall_time_slowest_s: run.wall_time_s,
        });
        return;
    };
    row.runs += 1;
    row.wall_time_slowest_s = row.wall_time_slowest_s.max(run.wall_time_s);
    if run.wall_time_s < row.wall_time_s {
        row.wall_time_s = run.wall_time_s;
        row.sphere_steps_per_s = rate;
    }
    row.peak_rss_mb = match (row.peak_rss_mb, run.peak_rss_mb) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    };
}

/// Runs the plan and returns the rows.
pub fn run(plan: &BenchPlan, work: &Path, log: &(dyn Fn(&str) + Sync)) -> Result<Vec<BenchRow>> {
    let BenchPlan {
        engines,
        sizes,
        psds,
        grids,
        steps,
        skin_per_max_radius,
        repeat,
    } = plan;
    let (steps, skin) = (*steps, *skin_per_max_radius);
    let mut rows = Vec::new();
    // A run that cannot be made (a size past the device's limits on one
    // grid, say) is reported and skipped: the rows already timed stay.
    let mut first_failure: Option<crate::error::Error> = None;
    for &psd in psds {
        for &n in sizes {
            let mut scenarios = Vec::new();
            for &grid in grids {
                let path = scaled_packing(n, psd, grid, steps, skin, work)?;
                scenarios.push((grid, Scenario::load(&path, LoadOptions::default())?));
            }
            let mut group: Vec<BenchRow> = Vec::new();
            for _ in 0..(*repeat).max(1) {
                for (grid, scenario) in &scenarios {
                    for &engine in engines {
                        let runs = match time_once(engine, scenario, *grid == grids[0], log) {
                            Ok(runs) => runs,
                            Err(e @ crate::error::Error::Interrupted { .. }) => return Err(e),
                            Err(e) => {
                                log(&format!(
                                    "N = {n} {psd:?} {}: {engine:?} not run: {e}",
                                    grid.name()
                                ));
                                first_failure.get_or_insert(e);
                                continue;
                            }
                        };
                        for run in runs {
                            log(&format!(
                                "N = {n} {psd:?} {}: {} {:.2} s, {:.3e} sphere-steps/s",
                                grid.name(),
                                run.engine,
                                run.wall_time_s,
                                n as f64 * steps as f64 / run.wall_time_s
                            ));
                            record(&mut group, run, n, psd, *grid, steps);
                        }
                    }
                }
            }
            let serial = group
                .iter()
                .find(|r| r.engine == "liggghts")
                .map(|r| r.sphere_steps_per_s);
            let np2 = group
                .iter()
                .find(|r| r.engine == "liggghts-np2")
                .map(|r| r.sphere_steps_per_s);
            for r in &mut group {
                r.ratio_to_liggghts = serial.map(|l| r.sphere_steps_per_s / l);
                r.ratio_to_liggghts_np2 = np2.map(|l| r.sphere_steps_per_s / l);
            }
            rows.extend(group);
        }
    }
    match first_failure {
        Some(e) if rows.is_empty() => Err(e),
        _ => Ok(rows),
    }
}

/// A row's cells, numbers in full (`precise`) or rounded for reading.
fn cells(r: &BenchRow, precise: bool) -> [String; 13] {
    let ratio = |x: Option<f64>| {
        if precise {
            x.map(|x| x.to_string())
        } else {
            x.map(|x| format!("{x:.2}"))
        }
    };
    let (missing, wall, rate, peak, slowest) = if precise {
        (
            String::new(),
            r.wall_time_s.to_string(),
            r.sphere_steps_per_s.to_string(),
            r.peak_rss_mb.map(|x| x.to_string()),
            r.wall_time_slowest_s.to_string(),
        )
    } else {
        (
            "–".to_string(),
            format!("{:.2}", r.wall_time_s),
            format!("{:.3e}", r.sphere_steps_per_s),
            r.peak_rss_mb.map(|x| format!("{x:.0}")),
            format!("{:.2}", r.wall_time_slowest_s),
        )
    };
    let psd = format!("{:?}", r.psd);
    [
        r.engine.clone(),
        r.n.to_string(),
        if precise { psd.to_lowercase() } else { psd },
        r.grid.clone(),
        r.steps.to_string(),
        wall,
        rate,
        r.bytes_per_sphere
            .map_or(missing.clone(), |b| b.to_string()),
        ratio(r.ratio_to_liggghts).unwrap_or(missing.clone()),
        ratio(r.ratio_to_liggghts_np2).unwrap_or(missing.clone()),
        peak.unwrap_or(missing),
        r.runs.to_string(),
        slowest,
    ]
}

pub fn csv(rows: &[BenchRow]) -> String {
    let mut out = String::from(
        "engine,n_spheres,psd,grid,steps,wall_time_s,sphere_steps_per_s,bytes_per_sphere,ratio_to_liggghts_serial,ratio_to_liggghts_np2,peak_rss_MB,runs,wall_time_slowest_s\n",
    );
    for r in rows {
        let _ = writeln!(out, "{}", cells(r, true).join(","));
    }
    out
}

pub fn markdown(rows: &[BenchRow]) -> String {
    let mut out = String::from(
        "| engine | N | PSD | grid | steps | wall time (s) | sphere-steps/s | bytes/sphere | × LIGGGHTS serial | × LIGGGHTS -np 2 | peak RSS (MB) | runs | slowest (s) |\n|---|---:|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n",
    );
    for r in rows {
        let _ = writeln!(out, "| {} |", cells(r, false).join(" | "));
    }
    out
}
