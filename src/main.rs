//! The `talus` command line.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};

use talus::bench::{self as benchmark, BenchEngine, Psd};
use talus::engine::choice::{self, CpuDevices};
use talus::engine::cpu::grid::CellGrid;
use talus::engine::cpu::CpuEngine;
use talus::engine::gpu::context::GpuContext;
use talus::engine::gpu::GpuEngine;
use talus::engine::{checkpoint, driver};
use talus::output;
use talus::refcodes::{self, reference as stored, Code};
use talus::scenario::{GridKind, LoadOptions, Scenario};
use talus::validate::{self as validation, EngineSetup, Perturbation, Suite};

#[derive(Parser)]
#[command(name = "talus", version, about = "Granular-physics validation harness")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Validate a scenario and print what a run of it would cost.
    Check {
        scenario: PathBuf,
        /// Accept a time step above the Rayleigh limit.
        #[arg(long)]
        force: bool,
    },
    /// Run a scenario and write its outputs (exit 3 if it turns numerically
    /// unsafe: the partial series is written and run.toml says "stopped").
    Run {
        #[arg(required_unless_present = "resume")]
        scenario: Option<PathBuf>,
        #[arg(long, value_enum, default_value_t = EngineChoice::Auto)]
        engine: EngineChoice,
        /// Output folder (created; existing files of the same names are replaced).
        #[arg(long, required_unless_present = "resume")]
        out: Option<PathBuf>,
        /// Override the scenario's neighbour grid.
        #[arg(long, value_enum)]
        grid: Option<GridKind>,
        /// Worker threads of the CPU engine (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// Accept a time step above the Rayleigh limit.
        #[arg(long)]
        force: bool,
        /// Write DIR/checkpoint.bin every K samples (0: never).
        #[arg(long, default_value_t = 10, value_name = "K")]
        checkpoint_every: u64,
        /// Continue the run in DIR from its last checkpoint, on the engine
        /// it started on; the result is that of an uninterrupted run.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["scenario", "out", "grid", "force", "engine"])]
        resume: Option<PathBuf>,
    },
    /// Write a scenario's input for a reference code (LIGGGHTS or YADE).
    Export {
        scenario: PathBuf,
        #[arg(long, value_enum)]
        to: Code,
        /// Output folder (created).
        #[arg(long)]
        out: PathBuf,
    },
    /// Run the reference codes on a case and store their results in
    /// reference/<case>/<code>/.
    Reference {
        /// A case name under reference/ (e.g. collision-pair), a case folder,
        /// or a scenario file.
        case: PathBuf,
        #[arg(long, value_enum, default_value_t = CodeChoice::All)]
        code: CodeChoice,
        /// MPI ranks for LIGGGHTS (runs it under mpirun when above 1).
        #[arg(long, default_value_t = 1)]
        np: usize,
        /// Run only this realization of an ensemble case (default: every
        /// one of the `realizations = K` its thresholds table declares).
        #[arg(long)]
        realization: Option<u32>,
        /// Runs of the reference codes at a time (default: the cores, over
        /// --np).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Run the cases, compare every metric with the stored LIGGGHTS and YADE
    /// references, and exit 1 on a regression (0: all pass, 2: an error).
    Validate(ValidateArgs),
    /// Measure the gate's power: run the ensemble cases unperturbed, then
    /// with each change of talus's physics (friction and restitution x0.8
    /// and x1.2, Young's modulus x2 and x0.5, the time step x2), and print
    /// each metric's response and detectable shift.
    Sensitivity(SensitivityArgs),
    /// Time the packing pour scaled to each N in each engine, side by side
    /// with LIGGGHTS (serial and mpirun -np 2) and YADE.
    Bench {
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["cpu", "gpu", "liggghts"])]
        engines: Vec<BenchEngine>,
        /// Sphere counts.
        #[arg(long, value_delimiter = ',', default_values_t = vec![1000, 8000])]
        n: Vec<usize>,
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["linked-list"])]
        grid: Vec<GridKind>,
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["narrow"])]
        psd: Vec<Psd>,
        /// Steps timed per run (from the start of the pour).
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Write bench.csv, bench.md and throughput.png here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads of the CPU engine (default: all cores).
        #[arg(long)]
        threads: Option<usize>,
        /// The CPU engine's Verlet-list skin as a fraction of the largest
        /// radius (default: the scenario default, 0.25; 0 rebuilds the list
        /// every step).
        #[arg(long)]
        skin: Option<f64>,
        /// Timed runs of each engine, in turn; the table gives the fastest
        /// (and the slowest) of them.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        repeat: u32,
    },
    /// Re-render a report folder written by `validate --report`, without
    /// running anything.
    Report {
        dir: PathBuf,
        /// A history to plot the trends of.
        #[arg(long)]
        history: Option<PathBuf>,
    },
    /// List the GPU adapters found and open the one the GPU engine would
    /// use (exit 2 if none, or if TALUS_REQUIRE_GPU=discrete and it is not
    /// a discrete GPU).
    Devices,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum CodeChoice {
    Liggghts,
    Yade,
    All,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum EngineChoice {
    /// The f64 reference engine.
    Cpu,
    /// The wgpu engine (f32); fails when no adapter exists.
    Gpu,
    /// The GPU engine when an adapter exists, else the CPU engine.
    Auto,
}

impl From<EngineChoice> for choice::EngineChoice {
    fn from(c: EngineChoice) -> Self {
        match c {
            EngineChoice::Cpu => choice::EngineChoice::Cpu,
            EngineChoice::Gpu => choice::EngineChoice::Gpu,
            EngineChoice::Auto => choice::EngineChoice::Auto,
        }
    }
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = talus::interrupt::install() {
        eprintln!(
            "error: cannot install the Ctrl-C handler: {e} (fix: run talus in a normal process)"
        );
        return ExitCode::from(2);
    }
    match cli.command.execute() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            let interrupted = matches!(
                e.downcast_ref::<talus::error::Error>(),
                Some(talus::error::Error::Interrupted { .. })
            );
            ExitCode::from(if interrupted {
                talus::interrupt::EXIT_INTERRUPTED
            } else {
                2
            })
        }
    }
}

/// An error and its causes on one line, each said once: a cause whose
/// text its parent already holds is left out.
fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if !line.contains(&text) {
            if !line.is_empty() {
                line.push_str(": ");
            }
            line.push_str(&text);
        }
    }
    line.replace('\n', " ⏎ ")
}

impl Command {
    fn execute(self) -> Result<ExitCode> {
        match self {
            Command::Validate(args) => validate(args),
            Command::Sensitivity(args) => sensitivity(args).map(|()| ExitCode::SUCCESS),
            Command::Run {
                scenario,
                engine,
                out,
                grid,
                threads,
                force,
                checkpoint_every,
                resume,
            } => {
                let start = match resume {
                    Some(dir) => Start::Resume(dir),
                    None => Start::Fresh {
                        scenario: scenario.expect("clap requires it"),
                        out: out.expect("clap requires it"),
                        engine,
                        grid,
                        force,
                    },
                };
                run(start, threads, checkpoint_every)
            }
            other => other.execute_plain().map(|()| ExitCode::SUCCESS),
        }
    }

    /// The commands that succeed or fail, without a verdict.
    fn execute_plain(self) -> Result<()> {
        match self {
            Command::Check { scenario, force } => check(&scenario, force),
            Command::Export { scenario, to, out } => export(&scenario, to, &out),
            Command::Reference {
                case,
                code,
                np,
                realization,
                jobs,
            } => reference(&case, code, np, realization, jobs),
            Command::Report { dir, history } => report(&dir, history.as_deref()),
            Command::Devices => devices(),
            Command::Bench {
                engines,
                n,
                grid,
                psd,
                steps,
                out,
                threads,
                skin,
                repeat,
            } => bench(
                &benchmark::BenchPlan {
                    engines,
                    sizes: n,
                    psds: psd,
                    grids: grid,
                    steps,
                    skin_per_max_radius: skin,
                    repeat,
                },
                out.as_deref(),
                threads,
            ),
            Command::Validate(_) | Command::Sensitivity(_) | Command::Run { .. } => {
                unreachable!("validate and run have their own exit codes")
            }
        }
    }
}

fn devices() -> Result<()> {
    let found = talus::engine::gpu::context::list_adapters();
    println!("adapters found: {}", found.len());
    for line in &found {
        println!("  {line}");
    }
    let ctx = GpuContext::new()?;
    println!("the GPU engine opens: {}", ctx.describe());
    println!("  {}", ctx.describe_limits());
    Ok(())
}

fn load(path: &Path, force: bool) -> Result<Scenario> {
    Ok(Scenario::load(
        path,
        LoadOptions {
            force_dt: force,
            ..LoadOptions::default()
        },
    )?)
}

fn check(path: &Path, force: bool) -> Result<()> {
    let s = load(path, force)?;
    let n = s.spheres.len();
    let cells = CellGrid::new(&s.domain, 2.0 * s.max_radius_m() + s.run.neighbour_skin_m).n_cells();
    let memory = CpuEngine::memory_bytes(&s);
    println!("{}: {} — ok", path.display(), s.name);
    println!("  spheres        {n}");
    println!("  total mass     {:.6e} kg", s.total_mass_kg());
    println!("  Rayleigh time  {:.4e} s", s.rayleigh_time_s);
    let origin = match s.run.dt_auto_limit_s {
        Some(limit) => format!(
            "auto: {limit:.4e} s lowered to divide the sample interval into {} steps",
            s.output.sample_every_steps
        ),
        None => "given".to_string(),
    };
    println!(
        "  dt             {:.4e} s ({origin}, {:.3} × Rayleigh time)",
        s.run.dt_s,
        s.run.dt_s / s.rayleigh_time_s
    );
    println!("  steps          {} ({} s)", s.run.steps, s.duration_s());
    println!(
        "  model, grid    {}, {} ({cells} cells)",
        s.run.model.name(),
        s.run.grid.name()
    );
    println!(
        "  memory (cpu)   {:.2} MiB ({} B per sphere)",
        memory as f64 / (1 << 20) as f64,
        CpuEngine::bytes_per_sphere(&s)
    );
    let gpu = GpuEngine::bytes_per_sphere(&s, false);
    let cpu_adapter = GpuEngine::bytes_per_sphere(&s, true);
    println!(
        "  memory (gpu)   {:.2} MiB ({gpu} B per sphere; {cpu_adapter} B on a CPU adapter such as lavapipe)",
        (gpu * n as u64 + talus::scenario::cells::BYTES_PER_CELL * cells as u64) as f64
            / (1 << 20) as f64
    );
    Ok(())
}

/// How a run starts: from a scenario, or from a run folder's checkpoint.
enum Start {
    Fresh {
        scenario: PathBuf,
        out: PathBuf,
        engine: EngineChoice,
        grid: Option<GridKind>,
        force: bool,
    },
    Resume(PathBuf),
}

/// Exit status of a run stopped by the numerical-safety check.
const EXIT_UNSAFE: u8 = 3;

fn run(start: Start, threads: Option<usize>, checkpoint_every: u64) -> Result<ExitCode> {
    // The run folder's lock, held until the outputs are written: a second
    // run or resume into the same folder is refused.
    let mut folder_lock = None;
    let (scenario, out, chosen, resumed) = match start {
        Start::Fresh {
            scenario,
            out,
            engine,
            grid,
            force,
        } => {
            let mut s = load(&scenario, force)?;
            if let Some(grid) = grid {
                s.run.grid = grid;
            }
            output::refuse_reference_folder(&out)?;
            let chosen = choice::choose(engine.into(), CpuDevices::Take)?;
            let identity = checkpoint::RunIdentity {
                talus_version: env!("CARGO_PKG_VERSION").to_string(),
                scenario: std::fs::canonicalize(&scenario)
                    .unwrap_or(scenario)
                    .display()
                    .to_string(),
                scenario_sha256: s.file_sha256.clone(),
                initial_csv_sha256: talus::io::sha256_hex(&output::initial_csv_bytes(&s)),
                engine: chosen.name().to_string(),
                grid: s.run.grid,
                force_dt: force,
            };
            (s, out, chosen, (identity, None))
        }
        Start::Resume(dir) => {
            if dir.is_dir() {
                folder_lock = Some(output::lock::FolderLock::acquire(&dir, "run --resume")?);
            }
            if !dir.join(checkpoint::FILE_NAME).exists() && dir.join("run.toml").exists() {
                anyhow::bail!(
                    "{}: the run has ended (run.toml is written: complete, or stopped as numerically unsafe), there is nothing to resume (fix: start a new run with `talus run SCENARIO --out DIR`)",
                    dir.display()
                );
            }
            let saved = checkpoint::read(&dir)?;
            let id = &saved.run;
            let scenario_path = PathBuf::from(&id.scenario);
            let mut s = load(&scenario_path, id.force_dt)?;
            if s.file_sha256 != id.scenario_sha256 {
                anyhow::bail!(
                    "{}: changed since the run in {} started (sha256 {} then, {} now) (fix: restore the scenario, or start the run again)",
                    scenario_path.display(),
                    dir.display(),
                    id.scenario_sha256,
                    s.file_sha256
                );
            }
            let initial = talus::io::sha256_hex(&output::initial_csv_bytes(&s));
            if initial != id.initial_csv_sha256 {
                anyhow::bail!(
                    "{}: its spheres changed since the run in {} started (initial.csv sha256 {} then, {initial} now) (fix: restore the sphere file, or start the run again)",
                    scenario_path.display(),
                    dir.display(),
                    id.initial_csv_sha256
                );
            }
            if id.talus_version != env!("CARGO_PKG_VERSION") {
                anyhow::bail!(
                    "{}: the checkpoint is from talus {}, this is {} (fix: resume with that version, or start the run again)",
                    dir.join(checkpoint::FILE_NAME).display(),
                    id.talus_version,
                    env!("CARGO_PKG_VERSION")
                );
            }
            s.run.grid = id.grid;
            let saved_choice = if id.engine == "gpu" {
                choice::EngineChoice::Gpu
            } else {
                choice::EngineChoice::Cpu
            };
            let chosen = choice::choose(saved_choice, CpuDevices::Take)?;
            output::remove_partial_files(&dir)?;
            eprintln!(
                "talus: resuming {} at step {} of {} ({} engine)",
                s.name, saved.progress.step, s.run.steps, id.engine
            );
            (
                s,
                dir,
                chosen,
                (saved.run, Some((saved.progress, saved.engine))),
            )
        }
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let (identity, resumed) = resumed;
    let bar = ProgressBar::new(scenario.run.steps).with_style(
        ProgressStyle::with_template("{elapsed_precise} [{bar:40}] {pos}/{len} steps, eta {eta}")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let lock = &mut folder_lock;
    // Set once the engine holds its starting state: an engine error after
    // it is the run's own (a resume would replay it), one before it may
    // be a refused checkpoint, which is kept.
    let stepping = std::sync::atomic::AtomicBool::new(false);
    let outcome = pool.install(|| -> talus::error::Result<_> {
        let mut engine = choice::open(chosen, &scenario)?;
        let progress = match resumed {
            Some((progress, state)) => {
                engine.restore_state(&state)?;
                Some(progress)
            }
            None => {
                // Only a scenario that loads and fits gets an output folder.
                std::fs::create_dir_all(&out).map_err(|e| talus::error::Error::io(&out, e))?;
                None
            }
        };
        if lock.is_none() {
            *lock = Some(output::lock::FolderLock::acquire(&out, "run")?);
        }
        if progress.is_none() {
            // A previous run's outputs, checkpoint and run.toml must not
            // stand beside this run's files.
            output::remove_previous_run(&out)?;
            output::write_initial(&out, &scenario)?;
        }
        stepping.store(true, std::sync::atomic::Ordering::Relaxed);
        let mut written = 0u64;
        let hooks = driver::Hooks {
            progress: &mut |step| bar.set_position(step),
            checkpoint_every_samples: checkpoint_every,
            checkpoint: &mut |p, engine| {
                checkpoint::write(&out, &identity, p, &engine.save_state()?)?;
                written += 1;
                checkpoint::inject_fault(written);
                Ok(())
            },
        };
        driver::run_from(&scenario, engine.as_mut(), progress, hooks)
    });
    bar.finish_and_clear();
    match outcome {
        Ok(record) => {
            output::write_run(&out, &scenario, &record, None)?;
            output::remove_checkpoint(&out)?;
            summarize(&scenario, &record, &out);
            Ok(ExitCode::SUCCESS)
        }
        Err(talus::error::Error::Unstable { violation, record }) => {
            output::write_run(&out, &scenario, &record, Some(&violation.to_string()))?;
            // Resuming would replay the same steps into the same stop (the
            // scenario cannot change under a resume), so the checkpoint,
            // as large as the state, goes as after a complete run.
            output::remove_checkpoint(&out)?;
            eprintln!(
                "error: numerically unsafe, run stopped: {violation}. The series up to the stop is in {} (run.toml: status = \"stopped\")",
                out.join("series.csv").display()
            );
            Ok(ExitCode::from(EXIT_UNSAFE))
        }
        Err(talus::error::Error::Interrupted { what, .. }) => {
            let next = if out.join(checkpoint::FILE_NAME).exists() {
                format!("`talus run --resume {}` continues it", out.display())
            } else {
                "no checkpoint was written (--checkpoint-every 0): run it again".to_string()
            };
            eprintln!("talus: interrupted: {what}; {next}");
            Ok(ExitCode::from(talus::interrupt::EXIT_INTERRUPTED))
        }
        Err(e @ talus::error::Error::Simulation { .. })
            if stepping.load(std::sync::atomic::Ordering::Relaxed) =>
        {
            // The same steps from the last checkpoint end in the same error.
            output::remove_checkpoint(&out)?;
            Err(e.into())
        }
        Err(e) => Err(e.into()),
    }
}

fn export(path: &Path, to: Code, out: &Path) -> Result<()> {
    let scenario = load(path, false)?;
    match to {
        Code::Liggghts => refcodes::liggghts::export(&scenario, out)?,
        Code::Yade => refcodes::yade::export(&scenario, out)?,
    }
    let run = match to {
        Code::Liggghts => format!("liggghts -in {}", refcodes::liggghts::SCRIPT),
        Code::Yade => format!(
            "TALUS_EXPORT_DIR=. yade -n -x -j1 {}",
            refcodes::yade::SCRIPT
        ),
    };
    println!(
        "talus export: {} for {} in {} (run there: {run})",
        scenario.name,
        to.name(),
        out.display()
    );
    Ok(())
}

/// A case name, a case folder or a scenario file, as a scenario path.
fn case_scenario(case: &Path) -> Result<PathBuf> {
    let candidates = [
        case.to_path_buf(),
        case.join("scenario.toml"),
        Path::new("reference").join(case).join("scenario.toml"),
    ];
    candidates
        .into_iter()
        .find(|p| p.is_file())
        .with_context(|| {
            format!(
                "no case `{}`: neither a scenario file, a folder with scenario.toml, nor a case of ./reference/ (known there: {}) (fix: give a case name under reference/, a case folder or a scenario file)",
                case.display(),
                known_cases(Path::new("reference")).join(", ")
            )
        })
}

/// The case folders (with a scenario.toml) under `dir`, sorted.
fn known_cases(dir: &Path) -> Vec<String> {
    let mut cases: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().join("scenario.toml").is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    cases.sort();
    cases
}

/// The realizations a case stores per code (YADE, LIGGGHTS) and its
/// design's count, as the thresholds.toml beside its folder declares (1
/// when it declares none, or has no table there).
fn declared_realizations(scenario_path: &Path) -> Result<(u32, u32, u32)> {
    let Some(case_dir) = scenario_path.parent() else {
        return Ok((1, 1, 1));
    };
    let file = case_dir
        .parent()
        .unwrap_or(Path::new("."))
        .join("thresholds.toml");
    let name = std::fs::canonicalize(case_dir)
        .ok()
        .and_then(|d| d.file_name().map(|n| n.to_string_lossy().into_owned()));
    if !file.is_file() || name.is_none() {
        return Ok((1, 1, 1));
    }
    let thresholds = validation::thresholds::Thresholds::load(&file)?;
    Ok(thresholds
        .cases
        .get(&name.unwrap_or_default())
        .map_or((1, 1, 1), |c| {
            (
                c.stored(Code::Yade),
                c.stored(Code::Liggghts),
                c.realizations,
            )
        }))
}

fn reference(
    case: &Path,
    choice: CodeChoice,
    np: usize,
    only: Option<u32>,
    jobs: Option<usize>,
) -> Result<()> {
    let path = case_scenario(case)?;
    let (stored_yade, stored_liggghts, declared) = declared_realizations(&path)?;
    let storage = stored::Storage::of(declared);
    let count = |code: Code| match code {
        Code::Yade => stored_yade,
        Code::Liggghts => stored_liggghts,
    };
    let most = stored_yade.max(stored_liggghts);
    let realizations: Vec<u32> = match only {
        Some(k) if k >= most => anyhow::bail!(
            "--realization {k}: the case stores {most} realization(s), 0 to {} (fix: give one of them, or change `realizations` in its thresholds table)",
            most - 1
        ),
        Some(k) => vec![k],
        None => (0..most).collect(),
    };
    let codes = match choice {
        CodeChoice::Liggghts => vec![Code::Liggghts],
        CodeChoice::Yade => vec![Code::Yade],
        CodeChoice::All => Code::ALL.to_vec(),
    };
    // Every binary and realization first, so a missing one stops the job
    // before any run.
    for &code in &codes {
        stored::locate(code)?;
    }
    let scenarios: Vec<Scenario> = realizations
        .iter()
        .map(|&k| {
            Ok(Scenario::load(
                &path,
                LoadOptions {
                    realization: k,
                    ..LoadOptions::default()
                },
            )?)
        })
        .collect::<Result<_>>()?;
    // The longest runs (YADE's) first, so the last to finish is short.
    let mut work: Vec<(usize, Code)> = Vec::new();
    for code in [Code::Yade, Code::Liggghts] {
        if codes.contains(&code) {
            work.extend(
                (0..scenarios.len())
                    .filter(|&i| scenarios[i].realization < count(code))
                    .map(|i| (i, code)),
            );
        }
    }
    if work.is_empty() {
        anyhow::bail!(
            "--realization {}: no chosen code stores it (fix: give a realization below the code's stored_realizations)",
            only.unwrap_or(0)
        );
    }
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let jobs = jobs
        .unwrap_or((cores / np.max(1)).max(1))
        .clamp(1, work.len());
    let report = |scenario: &Scenario,
                  code: Code,
                  record: &talus::record::RunRecord,
                  meta: &stored::ReferenceMeta| {
        let last = record.samples.last().expect("a reference samples its end");
        println!(
            "talus reference: {}{} with {} ({}) in {:.1} s: {} steps, final kinetic energy {:.4e} J, {} contacts, {} spheres; stored in {}",
            scenario.name,
            match storage {
                stored::Storage::Single => String::new(),
                stored::Storage::Ensemble => format!(" realization {}", scenario.realization),
            },
            code.name(),
            meta.version,
            meta.wall_time_s,
            meta.steps,
            last.kinetic_energy_j(),
            last.n_contacts,
            last.n_spheres,
            stored::reference_dir(scenario, code, storage).display()
        );
    };
    if work.len() == 1 {
        let (i, code) = work[0];
        let scenario = &scenarios[i];
        let bar = ProgressBar::new(scenario.run.steps).with_style(
            ProgressStyle::with_template(&format!(
                "{} {{elapsed_precise}} [{{bar:40}}] {{pos}}/{{len}} steps, eta {{eta}}",
                code.name()
            ))
            .expect("valid template")
            .progress_chars("=> "),
        );
        let (record, meta) =
            stored::run_and_store(scenario, code, np, storage, &|step| bar.set_position(step))?;
        bar.finish_and_clear();
        report(scenario, code, &record, &meta);
    } else {
        eprintln!(
            "talus reference: {} runs ({} realization(s) x {} code(s)), {jobs} at a time",
            work.len(),
            scenarios.len(),
            codes.len()
        );
        let next = std::sync::atomic::AtomicUsize::new(0);
        let first_error: std::sync::Mutex<Option<anyhow::Error>> = std::sync::Mutex::new(None);
        std::thread::scope(|scope| {
            for _ in 0..jobs {
                scope.spawn(|| loop {
                    if first_error.lock().expect("not poisoned").is_some() {
                        return;
                    }
                    let w = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                    let Some(&(i, code)) = work.get(w) else {
                        return;
                    };
                    let scenario = &scenarios[i];
                    match stored::run_and_store(scenario, code, np, storage, &|_| {}) {
                        Ok((record, meta)) => report(scenario, code, &record, &meta),
                        Err(e) => {
                            first_error
                                .lock()
                                .expect("not poisoned")
                                .get_or_insert(e.into());
                        }
                    }
                });
            }
        });
        if let Some(e) = first_error.into_inner().expect("not poisoned") {
            return Err(e);
        }
    }
    if only.is_none() && storage == stored::Storage::Ensemble {
        for &code in &codes {
            for removed in stored::prune_ensemble(&scenarios[0], code, count(code))? {
                println!(
                    "talus reference: removed {} (not part of the {} stored realizations)",
                    removed.display(),
                    count(code)
                );
            }
        }
    }
    Ok(())
}

/// The options of `talus validate`.
#[derive(clap::Args)]
struct ValidateArgs {
    #[arg(long, value_enum, default_value_t = Suite::Ci)]
    suite: Suite,
    /// Comma-separated case names (instead of the suite's).
    #[arg(long, value_delimiter = ',')]
    cases: Option<Vec<String>>,
    #[arg(long, value_enum, default_value_t = EngineChoice::Auto)]
    engine: EngineChoice,
    /// Write index.html, PNG plots, summary.json and the data here.
    #[arg(long)]
    report: Option<PathBuf>,
    /// Write a JUnit XML file (one test case per metric).
    #[arg(long)]
    junit: Option<PathBuf>,
    /// Append this run to a CSV history (and plot the trends in the report).
    #[arg(long)]
    history: Option<PathBuf>,
    /// Print the summary as JSON instead of the table.
    #[arg(long)]
    json: bool,
    /// A deliberate fault in talus's run, e.g. friction=0.1 or
    /// restitution=0.9, to see the gate fail (the references are untouched).
    #[arg(long)]
    perturb: Option<String>,
    /// The folder of the cases and thresholds.toml (default: reference/).
    #[arg(long)]
    references: Option<PathBuf>,
    /// Worker threads of the CPU engine (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Talus realizations of each ensemble case (default: as many as its
    /// references; fewer are judged by the references' spread).
    #[arg(long)]
    realizations: Option<u32>,
    /// Talus's first realization of an ensemble case: S runs clouds
    /// S..S+K-1, independent of the references' when S >= K (to measure
    /// the false-alarm rate).
    #[arg(long, default_value_t = 0)]
    realization_offset: u32,
}

/// The folder of the stored references, looked up in this order:
/// `--references DIR`, then `$TALUS_REFERENCES`, then `./reference/`
/// (never a path fixed when talus was built: a binary copied elsewhere
/// must not compare with its build tree's files).
fn reference_folder(given: Option<PathBuf>) -> Result<(PathBuf, &'static str)> {
    let (folder, how) = match given {
        Some(dir) => (dir, "--references"),
        None => match std::env::var_os("TALUS_REFERENCES") {
            Some(dir) => (PathBuf::from(dir), "TALUS_REFERENCES"),
            None => (
                PathBuf::from("reference"),
                "the current folder's reference/",
            ),
        },
    };
    if !folder.join("thresholds.toml").is_file() {
        anyhow::bail!(
            "{}: no thresholds.toml there (the references are looked up from --references, then $TALUS_REFERENCES, then ./reference/; this one came from {how}) (fix: run in the talus checkout, or give --references DIR)",
            folder.display()
        );
    }
    let folder = std::fs::canonicalize(&folder).map_err(|e| talus::error::Error::io(&folder, e))?;
    Ok((folder, how))
}

/// Refuses, before any case runs, outputs that could not be written at
/// the end: a --junit path that is a folder or in a missing one, a
/// --history file that is not a talus history.
fn check_outputs(a: &ValidateArgs) -> Result<()> {
    if let Some(file) = &a.junit {
        if file.is_dir() {
            anyhow::bail!(
                "--junit {}: is a folder (fix: give a file path, e.g. {})",
                file.display(),
                file.join("junit.xml").display()
            );
        }
        // Its folder may be the report's, which validate creates.
        let parent = file.parent().filter(|p| !p.as_os_str().is_empty());
        if parent.is_some_and(|p| !p.is_dir() && Some(p) != a.report.as_deref()) {
            anyhow::bail!(
                "--junit {}: the folder {} does not exist (fix: create it, or give another path)",
                file.display(),
                parent.unwrap_or(Path::new(".")).display()
            );
        }
    }
    if let Some(file) = &a.history {
        if file.exists() {
            validation::history::read(file)?;
        } else if file
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .is_some_and(|p| !p.is_dir())
        {
            anyhow::bail!(
                "--history {}: its folder does not exist (fix: create it, or give another path)",
                file.display()
            );
        }
    }
    if let Some(dir) = &a.report {
        if dir.exists() && !dir.is_dir() {
            anyhow::bail!(
                "--report {}: is a file (fix: give a folder path)",
                dir.display()
            );
        }
    }
    Ok(())
}

fn validate(a: ValidateArgs) -> Result<ExitCode> {
    check_outputs(&a)?;
    // Held to the end: a second validate into the same report folder is
    // refused instead of interleaving its files with this one's.
    let lock = a
        .report
        .as_deref()
        .map(|dir| output::lock::FolderLock::acquire(dir, "validate"))
        .transpose()?;
    let outcome = validate_locked(a);
    if let (Err(_), Some(lock)) = (&outcome, lock) {
        lock.abandon();
    }
    outcome
}

/// The engine that runs the cases: the CPU, a GPU, or a GPU where one is
/// found (else the CPU; a CPU device such as lavapipe is passed over: a
/// correctness device, slower than the CPU engine at an ensemble's dozens
/// of runs).
fn engine_setup(choice: EngineChoice, threads: Option<usize>) -> Result<EngineSetup> {
    Ok(match choice::choose(choice.into(), CpuDevices::PassOver)? {
        choice::Chosen::Cpu => EngineSetup::Cpu {
            threads: threads.unwrap_or(0),
        },
        // validate opens a context of its own for each case.
        choice::Chosen::Gpu(_) => EngineSetup::Gpu,
    })
}

/// The options of `talus sensitivity`.
#[derive(clap::Args)]
struct SensitivityArgs {
    #[arg(long, value_enum, default_value_t = Suite::Full)]
    suite: Suite,
    /// Comma-separated case names (instead of the suite's ensemble cases).
    #[arg(long, value_delimiter = ',')]
    cases: Option<Vec<String>>,
    #[arg(long, value_enum, default_value_t = EngineChoice::Auto)]
    engine: EngineChoice,
    /// Perturbations, `;`-separated (default: the seven of the help above),
    /// e.g. "friction*=0.8;dt_s*=2".
    #[arg(long, value_delimiter = ';')]
    perturb: Option<Vec<String>>,
    /// Talus realizations per case (default: as many as its references).
    #[arg(long)]
    realizations: Option<u32>,
    #[arg(long)]
    references: Option<PathBuf>,
    #[arg(long)]
    threads: Option<usize>,
    /// Write sensitivity.md, sensitivity.json and the unperturbed run's
    /// report with the table (index.html) here.
    #[arg(long)]
    out: Option<PathBuf>,
}

fn sensitivity(a: SensitivityArgs) -> Result<()> {
    let (reference_dir, found_by) = reference_folder(a.references)?;
    let thresholds =
        validation::thresholds::Thresholds::load(&reference_dir.join("thresholds.toml"))?;
    let cases: Vec<String> = a.cases.unwrap_or_else(|| {
        a.suite
            .cases()
            .iter()
            .filter(|c| thresholds.cases.get(**c).is_some_and(|t| t.is_ensemble()))
            .map(|c| c.to_string())
            .collect()
    });
    if let Some(c) = cases
        .iter()
        .find(|c| thresholds.cases.get(*c).is_some_and(|t| !t.is_ensemble()))
    {
        anyhow::bail!("--cases {c}: a deterministic case (one realization) has no ensemble to measure power on (fix: name ensemble cases, e.g. packing-small)");
    }
    if cases.is_empty() {
        anyhow::bail!("the suite has no ensemble case (fix: give --suite full or --cases)");
    }
    let perturbations = match a.perturb {
        None => validation::sensitivity::standard_perturbations(),
        Some(list) => list
            .iter()
            .map(|p| {
                p.parse::<Perturbation>()
                    .map_err(|why| anyhow::anyhow!("--perturb {p}: {why}"))
            })
            .collect::<Result<_>>()?,
    };
    // Held to the end, as validate holds its report folder.
    let _lock = a
        .out
        .as_deref()
        .map(|dir| output::lock::FolderLock::acquire(dir, "sensitivity"))
        .transpose()?;
    let options = validation::Options {
        reference_dir,
        found_by,
        cases,
        engine: engine_setup(a.engine, a.threads)?,
        perturbation: None,
        realizations: a.realizations,
        realization_offset: 0,
    };
    let bar = ProgressBar::new(1).with_style(
        ProgressStyle::with_template("{msg} {elapsed_precise} [{bar:40}] {pos}/{len} steps")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let write_table = |dir: &std::path::Path, s: &validation::sensitivity::Sensitivity| {
        let table = validation::sensitivity::table_markdown(s);
        talus::io::write_atomically(&dir.join("sensitivity.md"), |w| {
            std::io::Write::write_all(w, table.as_bytes())
        })
    };
    let (result, baseline_runs) = validation::sensitivity::run(
        &options,
        &perturbations,
        &|what, step, steps| {
            bar.set_message(what.to_string());
            bar.set_length(steps);
            bar.set_position(step);
        },
        &mut |so_far| {
            if let Some(dir) = &a.out {
                write_table(dir, so_far)?;
            }
            Ok(())
        },
    )?;
    bar.finish_and_clear();
    let table = validation::sensitivity::table_markdown(&result);
    print!("{table}");
    if let Some(dir) = &a.out {
        write_table(dir, &result)?;
        talus::report::write(dir, &result.baseline, &baseline_runs, None, Some(&result))?;
    }
    Ok(())
}

fn validate_locked(a: ValidateArgs) -> Result<ExitCode> {
    let engine = engine_setup(a.engine, a.threads)?;
    let perturbation = a
        .perturb
        .as_deref()
        .map(|text| {
            text.parse::<Perturbation>()
                .map_err(|why| anyhow::anyhow!("--perturb {text}: {why}"))
        })
        .transpose()?;
    let cases = a
        .cases
        .unwrap_or_else(|| a.suite.cases().iter().map(|c| c.to_string()).collect());
    let (reference_dir, found_by) = reference_folder(a.references)?;
    let options = validation::Options {
        reference_dir,
        found_by,
        cases,
        engine,
        perturbation,
        realizations: a.realizations,
        realization_offset: a.realization_offset,
    };
    let bar = ProgressBar::new(1).with_style(
        ProgressStyle::with_template("{msg} {elapsed_precise} [{bar:40}] {pos}/{len} steps")
            .expect("valid template")
            .progress_chars("=> "),
    );
    let (summary, runs) = validation::validate(&options, &|case, step, steps| {
        bar.set_message(case.to_string());
        bar.set_length(steps);
        bar.set_position(step);
    })?;
    bar.finish_and_clear();
    if let Some(file) = &a.history {
        validation::history::append(file, &summary)?;
    }
    if let Some(dir) = &a.report {
        let history = a
            .history
            .as_deref()
            .map(validation::history::read)
            .transpose()?;
        talus::report::write(dir, &summary, &runs, history.as_ref(), None)?;
    }
    if let Some(file) = &a.junit {
        let xml = talus::report::junit::junit_xml(&summary);
        talus::io::write_atomically(file, |w| std::io::Write::write_all(w, xml.as_bytes()))?;
    }
    if a.json {
        println!("{}", serde_json::to_string_pretty(&summary)?);
    } else {
        print!("{}", talus::report::table_text(&summary));
        let failed = summary
            .results
            .iter()
            .filter(|r| r.verdict == validation::Verdict::Fail)
            .count();
        println!(
            "talus validate: {}{} on {} [{}] against {}, {} cases, {} metrics, {failed} failed, {:.1} s{}",
            if summary.passed() { "PASS" } else { "FAIL" },
            perturbation.map_or(String::new(), |p| format!(
                " (talus perturbed by {p}, the references not)"
            )),
            summary.engine,
            summary.device,
            summary.references,
            summary.cases.len(),
            summary.results.len(),
            summary.wall_time_s,
            a.report.as_ref().map_or(String::new(), |d| format!(
                "; report in {}",
                d.join("index.html").display()
            ))
        );
    }
    Ok(if summary.passed() {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    })
}

fn bench(plan: &benchmark::BenchPlan, out: Option<&Path>, threads: Option<usize>) -> Result<()> {
    if let Some(n) = plan.sizes.iter().find(|&&n| n == 0) {
        anyhow::bail!("--n {n}: a bench needs at least one sphere (fix: give counts >= 1, e.g. --n 1000,8000)");
    }
    if plan.steps == 0 {
        anyhow::bail!(
            "--steps 0: nothing would be timed (fix: give at least 1 step, e.g. --steps 2000)"
        );
    }
    if let Some(dir) = out.filter(|d| d.exists() && !d.is_dir()) {
        anyhow::bail!(
            "--out {}: is a file (fix: give a folder path)",
            dir.display()
        );
    }
    if let Some(skin) = plan.skin_per_max_radius {
        if !(skin.is_finite() && skin >= 0.0) {
            anyhow::bail!("--skin {skin}: give a fraction of the largest radius >= 0, e.g. 0.25");
        }
    }
    for &engine in &plan.engines {
        match engine {
            BenchEngine::Liggghts => drop(stored::locate(Code::Liggghts)?),
            BenchEngine::Yade => drop(stored::locate(Code::Yade)?),
            BenchEngine::Gpu => eprintln!("talus: GPU adapter {}", GpuContext::new()?.describe()),
            BenchEngine::Cpu => {}
        }
    }
    let work = tempfile::tempdir().context("cannot make a temporary folder")?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let rows = pool
        .install(|| benchmark::run(plan, work.path(), &|line| eprintln!("talus bench: {line}")))?;
    let table = benchmark::markdown(&rows);
    print!("{table}");
    if let Some(dir) = out {
        std::fs::create_dir_all(dir).map_err(|e| talus::error::Error::io(dir, e))?;
        let csv = benchmark::csv(&rows);
        talus::io::write_atomically(&dir.join("bench.csv"), |w| {
            std::io::Write::write_all(w, csv.as_bytes())
        })?;
        talus::io::write_atomically(&dir.join("bench.md"), |w| {
            std::io::Write::write_all(w, table.as_bytes())
        })?;
        let mut names: Vec<String> = rows
            .iter()
            .map(|r| format!("{} {:?} {}", r.engine, r.psd, r.grid))
            .collect();
        names.dedup();
        let curves = names
            .iter()
            .map(|name| {
                talus::report::plots::Curve::line(
                    name.clone(),
                    rows.iter()
                        .filter(|r| &format!("{} {:?} {}", r.engine, r.psd, r.grid) == name)
                        .map(|r| (r.n as f64, r.sphere_steps_per_s))
                        .collect(),
                )
            })
            .collect();
        talus::report::plots::line_plot(
            &dir.join("throughput.png"),
            &talus::report::plots::LinePlot {
                title: &format!("throughput over {} steps of the pour", plan.steps),
                x_label: "spheres N",
                y_label: "sphere-steps per second",
                log_y: true,
                curves,
                band: None,
                markers: true,
            },
        )?;
        println!(
            "talus bench: wrote {}/{{bench.csv, bench.md, throughput.png}}",
            dir.display()
        );
    }
    Ok(())
}

fn report(dir: &Path, history: Option<&Path>) -> Result<()> {
    let _lock = dir
        .is_dir()
        .then(|| output::lock::FolderLock::acquire(dir, "report"))
        .transpose()?;
    let history = history.map(validation::history::read).transpose()?;
    let summary = talus::report::rerender(dir, history.as_ref())?;
    println!(
        "talus report: {} ({} metrics) re-rendered in {}",
        if summary.passed() { "PASS" } else { "FAIL" },
        summary.results.len(),
        dir.join("index.html").display()
    );
    Ok(())
}

fn summarize(s: &Scenario, r: &talus::record::RunRecord, out: &Path) {
    let last = r.samples.last().expect("a run samples its end");
    let n = s.spheres.len();
    let removed = n as u64 - last.n_spheres - last.n_lost;
    println!(
        "talus run: {} on {} [{}] ({}, {} grid)",
        s.name,
        r.engine,
        r.device,
        s.run.model.name(),
        s.run.grid.name()
    );
    println!(
        "  spheres        {n} at start, {} at end ({removed} discharged, {} lost)",
        last.n_spheres, last.n_lost
    );
    println!(
        "  steps          {} × {:.3e} s = {:.4} s",
        r.steps, s.run.dt_s, last.t_s
    );
    println!(
        "  wall time      {:.2} s ({:.3e} sphere-steps/s)",
        r.wall_time_s,
        n as f64 * r.steps as f64 / r.wall_time_s
    );
    println!(
        "  final energy   kinetic {:.4e} J (rotational {:.4e} J), gravitational {:.4e} J, elastic {:.4e} J",
        last.kinetic_energy_j(),
        last.ke_rot_j,
        last.pe_grav_j,
        last.e_elastic_j
    );
    println!(
        "  contacts       {} sphere-sphere, {} sphere-wall, max overlap δ/R* {:.4e}",
        last.n_contacts, last.n_wall_contacts, last.overlap_max_rel
    );
    if s.discharge.is_some() {
        println!("  discharged     {:.4e} kg", last.discharged_kg);
    }
    println!(
        "  outputs        {}/{{initial.csv, series.csv, final.csv, final.vtk, run.toml}}",
        out.display()
    );
}
