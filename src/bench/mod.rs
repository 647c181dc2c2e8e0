//! `talus bench`: packing-poly scaled to N spheres in three regimes (the
//! pour, the settled bed, its discharge: `scenes`), run for a fixed number
//! of steps in each engine, timed the same way: the time-stepping loop
//! alone (talus's steps; LIGGGHTS' "Loop time"; YADE's `O.run`), not
//! start-up or input, as sphere-steps per second, with the contacts per
//! sphere at the last step, memory per sphere where talus knows it, the peak
//! resident memory of talus's process during its run, and the ratios to
//! LIGGGHTS serial and under `mpirun -np 2`.

mod scenes;
mod table;

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

pub use scenes::{
    contacts_per_sphere, default_bed_cache, scaled_packing, settled_bed, Regime, Scene,
    SETTLE_STEPS,
};
pub use table::{csv, markdown};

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
    /// Once per thread count of `--threads`.
    Cpu,
    Gpu,
    /// Serial, and again under `mpirun -np 2` with a processor grid that
    /// splits the box across (x, y), never along z.
    Liggghts,
    /// With one thread (`-j1`) and two (`-j2`).
    Yade,
}

/// How LIGGGHTS runs in the bench (and in every export): stated under the
/// table.
pub const LIGGGHTS_SETTINGS: &str = "LIGGGHTS: `processors * * 1` (the box split across x and y, so a settled bed is shared by the ranks), `neighbor <largest radius> bin`, `neigh_modify delay 0` (a rebuild whenever a sphere has moved half the skin), atoms sorted spatially every 1000 steps (LIGGGHTS' default), `newton off`";

/// One row of the table.
#[derive(Debug, Clone, Serialize)]
pub struct BenchRow {
    pub engine: String,
    /// How the engine ran: threads, ranks, processor grid.
    pub configuration: String,
    pub regime: Regime,
    pub n: usize,
    pub psd: Psd,
    pub grid: String,
    pub steps: u64,
    /// The fastest of `runs` timed runs (the least disturbed by whatever
    /// else the machine did), and the slowest.
    pub wall_time_s: f64,
    pub sphere_steps_per_s: f64,
    /// Sphere–sphere contacts per sphere at the last step (of the fastest
    /// run), counted from positions by the metrics' code.
    pub contacts_per_sphere: f64,
    /// What talus allocates per sphere (state, history, grid); None for
    /// the reference codes.
    pub bytes_per_sphere: Option<u64>,
    /// Throughput relative to serial LIGGGHTS at the same regime, N and PSD.
    pub ratio_to_liggghts: Option<f64>,
    /// The same relative to LIGGGHTS under `mpirun -np 2` (what two cores
    /// of the other code give: the CPU engine's yardstick on two threads).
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

/// One timed run of talus: wall time, bytes per sphere, contacts per
/// sphere at the end, and a description of the device (with the
/// neighbour-list statistics).
struct TalusTiming {
    wall_s: f64,
    bytes_per_sphere: u64,
    contacts_per_sphere: f64,
    about: String,
}

/// Steps the GPU engine takes after the timed ones, each stage timestamped
/// (`GpuEngine::profile`), at most: never more than the timed steps (a
/// large N timed over a few steps on lavapipe spent most of its run here).
const PROFILED_STEPS: u32 = 100;

fn time_engine(scenario: &Scenario, engine: BenchEngine) -> Result<TalusTiming> {
    fn steps(e: &mut dyn Engine, n: u64) -> Result<(f64, f64)> {
        let started = Instant::now();
        for _ in 0..n {
            e.step()?;
        }
        // The GPU works asynchronously: a sample waits for every step.
        e.sample()?;
        let wall = started.elapsed().as_secs_f64();
        let spheres = e.spheres()?;
        Ok((wall, contacts_per_sphere(spheres.iter().map(|(_, s)| s))))
    }
    Ok(match engine {
        BenchEngine::Cpu => {
            let mut e = CpuEngine::new(scenario)?;
            let (wall_s, contacts) = steps(&mut e, scenario.run.steps)?;
            let (builds, listed) = e.neighbour_stats();
            TalusTiming {
                wall_s,
                bytes_per_sphere: CpuEngine::bytes_per_sphere(scenario) as u64,
                contacts_per_sphere: contacts,
                about: format!(
                    "{}; skin {:e} m: {builds} neighbour-list builds, {listed:.1} listed partners per sphere",
                    e.device(),
                    scenario.run.neighbour_skin_m
                ),
            }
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
            let (wall_s, contacts) = steps(&mut e, scenario.run.steps)?;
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
                    let step_s = wall_s / scenario.run.steps.max(1) as f64;
                    format!(
                        "; device time per step over {} more steps, each stage its own pass: {} (together {:.0} % of a timed step)",
                        p.steps,
                        stages.join(", "),
                        100.0 * staged_s / step_s
                    )
                }
                None => "; no device timestamps".to_string(),
            };
            TalusTiming {
                wall_s,
                bytes_per_sphere: GpuEngine::bytes_per_sphere(scenario, e.keeps_state_texels()),
                contacts_per_sphere: contacts,
                about: format!(
                    "{}; {builds} neighbour-list builds; row tables in {} buffer(s) each{profile}",
                    e.device(),
                    e.row_chunks()
                ),
            }
        }
    })
}

/// What to run: every engine on every (regime, N, PSD, grid).
#[derive(Debug, Clone)]
pub struct BenchPlan {
    pub engines: Vec<BenchEngine>,
    pub regimes: Vec<Regime>,
    pub sizes: Vec<usize>,
    pub psds: Vec<Psd>,
    pub grids: Vec<GridKind>,
    pub steps: u64,
    /// The CPU engine's Verlet skin as a fraction of the largest radius
    /// (None: the scenario default).
    pub skin_per_max_radius: Option<f64>,
    /// The CPU engine's thread counts, one row each (0: all cores).
    pub cpu_threads: Vec<usize>,
    /// Timed runs of each engine, taken in turn (every engine once, then
    /// again), so that a slow spell of the machine does not fall on one
    /// engine alone; rows give the fastest and the slowest.
    pub repeat: u32,
    /// Where settled beds are cached.
    pub bed_cache: PathBuf,
    /// The engine that settles a bed the first time (the GPU's where the
    /// CPU would take too long).
    pub bed_maker: BenchEngine,
}

/// One timed run: engine name and configuration, wall time, contacts per
/// sphere at the end, bytes per sphere and peak memory (talus's engines
/// only).
struct TimedRun {
    engine: String,
    configuration: String,
    wall_time_s: f64,
    contacts_per_sphere: f64,
    bytes_per_sphere: Option<u64>,
    peak_rss_mb: Option<f64>,
}

fn threads_named(threads: usize) -> String {
    let threads = if threads == 0 {
        rayon::current_num_threads()
    } else {
        threads
    };
    format!("{threads} thread{}", if threads == 1 { "" } else { "s" })
}

/// Times `engine` once on the scenario (the CPU engine at each thread
/// count, LIGGGHTS serial and `-np 2`, YADE `-j1` and `-j2`). The
/// reference codes do not have talus's grids: they run with the first
/// grid's scenario only.
fn time_once(
    engine: BenchEngine,
    scenario: &Scenario,
    first_grid: bool,
    cpu_threads: &[usize],
    log: &(dyn Fn(&str) + Sync),
) -> Result<Vec<TimedRun>> {
    let reference_run = |name: &str, configuration: &str, code: Code, np: usize| {
        let (record, meta) = reference::run_code(scenario, code, np, &|_| {})?;
        Ok::<_, Error>(TimedRun {
            engine: name.to_string(),
            configuration: configuration.to_string(),
            wall_time_s: meta.loop_time_s.unwrap_or(meta.wall_time_s),
            contacts_per_sphere: contacts_per_sphere(
                record.final_state.spheres.iter().map(|(_, s)| s),
            ),
            bytes_per_sphere: None,
            peak_rss_mb: None,
        })
    };
    let talus_run = |name: &str, configuration: String| -> Result<TimedRun> {
        let measured = reset_peak_rss();
        let t = time_engine(scenario, engine)?;
        log(&format!("{name} ({configuration}) [{}]", t.about));
        Ok(TimedRun {
            engine: name.to_string(),
            configuration,
            wall_time_s: t.wall_s,
            contacts_per_sphere: t.contacts_per_sphere,
            bytes_per_sphere: Some(t.bytes_per_sphere),
            peak_rss_mb: measured.then(peak_rss_mb).flatten(),
        })
    };
    Ok(match engine {
        BenchEngine::Cpu => {
            let mut runs = Vec::new();
            for &threads in cpu_threads {
                let pool = rayon::ThreadPoolBuilder::new()
                    .num_threads(threads)
                    .build()
                    .map_err(|e| Error::Resources {
                        message: format!("cannot start {threads} worker threads: {e}"),
                        fix: "give fewer --threads".into(),
                    })?;
                runs.push(pool.install(|| talus_run("cpu", threads_named(threads)))?);
            }
            runs
        }
        BenchEngine::Gpu => vec![talus_run("gpu", "-".to_string())?],
        BenchEngine::Liggghts if first_grid => vec![
            reference_run("liggghts", "serial", Code::Liggghts, 1)?,
            reference_run(
                "liggghts-np2",
                "mpirun -np 2; processors * * 1",
                Code::Liggghts,
                2,
            )?,
        ],
        BenchEngine::Yade if first_grid => vec![
            reference_run("yade", "-j1", Code::Yade, 1)?,
            reference_run("yade-j2", "-j2", Code::Yade, 2)?,
        ],
        _ => Vec::new(),
    })
}

/// Where a run's row goes: its scene and how it ran.
#[derive(Clone, Copy)]
struct RowKey<'a> {
    scene: &'a Scene,
    grid: &'a str,
}

/// Adds a run to its row of the group (engine, configuration and grid),
/// keeping the fastest run's time (and its contacts) and the slowest's.
fn record(group: &mut Vec<BenchRow>, run: TimedRun, key: RowKey) {
    let scene = key.scene;
    let grid = if run.bytes_per_sphere.is_some() {
        key.grid
    } else {
        "-"
    };
    let rate = scene.n as f64 * scene.steps as f64 / run.wall_time_s;
    let Some(row) = group
        .iter_mut()
        .find(|r| r.engine == run.engine && r.configuration == run.configuration && r.grid == grid)
    else {
        group.push(BenchRow {
            engine: run.engine,
            configuration: run.configuration,
            regime: scene.regime,
            n: scene.n,
            psd: scene.psd,
            grid: grid.to_string(),
            steps: scene.steps,
            wall_time_s: run.wall_time_s,
            sphere_steps_per_s: rate,
            contacts_per_sphere: run.contacts_per_sphere,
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
        row.contacts_per_sphere = run.contacts_per_sphere;
    }
    row.peak_rss_mb = match (row.peak_rss_mb, run.peak_rss_mb) {
        (Some(a), Some(b)) => Some(a.max(b)),
        (a, b) => a.or(b),
    };
}

/// Runs the plan and returns the rows, regime by regime.
pub fn run(plan: &BenchPlan, work: &Path, log: &(dyn Fn(&str) + Sync)) -> Result<Vec<BenchRow>> {
    let mut rows = Vec::new();
    // A run that cannot be made (a size past the device's limits on one
    // grid, say) is reported and skipped: the rows already timed stay.
    let mut first_failure: Option<Error> = None;
    for &regime in &plan.regimes {
        for &psd in &plan.psds {
            for &n in &plan.sizes {
                let bed = match regime {
                    Regime::Pour => None,
                    _ => Some(settled_bed(n, psd, plan.bed_maker, &plan.bed_cache, log)?),
                };
                let mut scenes = Vec::new();
                for &grid in &plan.grids {
                    let scene = Scene {
                        regime,
                        n,
                        psd,
                        grid,
                        steps: plan.steps,
                        skin_per_max_radius: plan.skin_per_max_radius,
                    };
                    let path = scene.write(bed.as_deref(), work)?;
                    scenes.push((scene, Scenario::load(&path, LoadOptions::default())?));
                }
                let mut group: Vec<BenchRow> = Vec::new();
                for _ in 0..plan.repeat.max(1) {
                    for (scene, scenario) in &scenes {
                        let grid = scene.grid.name();
                        let first_grid = scene.grid == plan.grids[0];
                        for &engine in &plan.engines {
                            let what = format!("{} N = {n} {psd:?} {grid}", regime.name());
                            let runs = match time_once(
                                engine,
                                scenario,
                                first_grid,
                                &plan.cpu_threads,
                                log,
                            ) {
                                Ok(runs) => runs,
                                Err(e @ Error::Interrupted { .. }) => return Err(e),
                                Err(e) => {
                                    log(&format!("{what}: {engine:?} not run: {e}"));
                                    first_failure.get_or_insert(e);
                                    continue;
                                }
                            };
                            for run in runs {
                                log(&format!(
                                    "{what}: {} ({}) {:.2} s, {:.3e} sphere-steps/s, {:.2} contacts per sphere",
                                    run.engine,
                                    run.configuration,
                                    run.wall_time_s,
                                    n as f64 * plan.steps as f64 / run.wall_time_s,
                                    run.contacts_per_sphere
                                ));
                                record(&mut group, run, RowKey { scene, grid });
                            }
                        }
                    }
                }
                let rate_of = |name: &str| {
                    group
                        .iter()
                        .find(|r| r.engine == name)
                        .map(|r| r.sphere_steps_per_s)
                };
                let (serial, np2) = (rate_of("liggghts"), rate_of("liggghts-np2"));
                for r in &mut group {
                    r.ratio_to_liggghts = serial.map(|l| r.sphere_steps_per_s / l);
                    r.ratio_to_liggghts_np2 = np2.map(|l| r.sphere_steps_per_s / l);
                }
                rows.extend(group);
            }
        }
    }
    match first_failure {
        Some(e) if rows.is_empty() => Err(e),
        _ => Ok(rows),
    }
}
