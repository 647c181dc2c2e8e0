//! The `talus` command line: its arguments, and the dispatch to the
//! commands' implementations in `commands`.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand, ValueEnum};

use talus::bench::{self as benchmark, BenchEngine, Psd, Regime};
use talus::engine::choice;
use talus::refcodes::Code;
use talus::scenario::GridKind;
use talus::validate::Suite;

mod commands;

use commands::{
    bench, case_new, check, devices, export, reference, report, run, sensitivity,
    thresholds_suggest, validate, Start,
};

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
        /// MPI ranks (LIGGGHTS) or threads (YADE) of the job scripts the
        /// folder gets (job.sh for mpirun, job.slurm for Slurm).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=4096))]
        np: u64,
        /// Which realization (initial cloud) of an ensemble case to export.
        #[arg(long, default_value_t = 0)]
        realization: u32,
    },
    /// Run the reference codes on a case and store their results in
    /// reference/<case>/<code>/ (or, with --suite, on every case of a
    /// suite; the contact suite's impacts go to reference/contact/).
    Reference {
        /// A case name under reference/ (e.g. collision-pair), a case folder,
        /// or a scenario file.
        #[arg(required_unless_present = "suite", conflicts_with = "suite")]
        case: Option<PathBuf>,
        /// Every case of a suite instead of one (contact: each impact of
        /// the contact suite, exported and run in the codes).
        #[arg(long, value_enum, conflicts_with_all = ["import", "realization", "realizations"])]
        suite: Option<talus::validate::Suite>,
        #[arg(long, value_enum, default_value_t = CodeChoice::All)]
        code: CodeChoice,
        /// MPI ranks for LIGGGHTS (runs it under mpirun when above 1),
        /// OpenMP threads for YADE (-jN).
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
        /// The folder of the cases (default: $TALUS_REFERENCES, else
        /// ./reference/).
        #[arg(long)]
        references: Option<PathBuf>,
        /// Store the run of a job folder made by `talus export --np N` and
        /// run elsewhere (a cluster), after checking it belongs to the case.
        #[arg(long, conflicts_with_all = ["code", "np", "realization", "realizations", "jobs"])]
        import: Option<PathBuf>,
        /// Run K realizations (independent clouds) of a case whose
        /// thresholds table declares none yet: 1, or 3 to 100.
        #[arg(long)]
        realizations: Option<u32>,
    },
    /// Run the cases, compare every metric with the stored LIGGGHTS and YADE
    /// references, and exit 1 on a regression (0: all pass, 2: an error).
    Validate(ValidateArgs),
    /// Measure the gate's power: run the ensemble cases unperturbed, then
    /// with each change of talus's physics (friction and restitution x0.8
    /// and x1.2, Young's modulus x2 and x0.5, the time step x2), and print
    /// each metric's response and detectable shift.
    Sensitivity(SensitivityArgs),
    /// Time packing-poly scaled to each N in three regimes (the pour, the
    /// settled bed, its discharge) in each engine, side by side with
    /// LIGGGHTS (serial and mpirun -np 2) and YADE.
    Bench {
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["cpu", "gpu", "liggghts"])]
        engines: Vec<BenchEngine>,
        /// The regimes, one table each: the pour's first steps, the settled
        /// bed at rest (every contact live), the bed discharging.
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["pour", "dense", "discharge"])]
        regime: Vec<Regime>,
        /// Sphere counts.
        #[arg(long, value_delimiter = ',', default_values_t = vec![1000, 8000])]
        n: Vec<usize>,
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["linked-list"])]
        grid: Vec<GridKind>,
        #[arg(long, value_enum, value_delimiter = ',', default_values = ["narrow"])]
        psd: Vec<Psd>,
        /// Steps timed per run (from the start of the pour, or of the
        /// settled bed).
        #[arg(long, default_value_t = 2000)]
        steps: u64,
        /// Write bench.csv, bench.md and throughput.png here.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads of the CPU engine, one row each (default: all
        /// cores), e.g. --threads 1,2.
        #[arg(long, value_delimiter = ',')]
        threads: Vec<usize>,
        /// The CPU engine's Verlet-list skin as a fraction of the largest
        /// radius (default: the scenario default, 0.25; 0 rebuilds the list
        /// every step).
        #[arg(long)]
        skin: Option<f64>,
        /// Timed runs of each engine, in turn; the table gives the fastest
        /// (and the slowest) of them.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u32).range(1..))]
        repeat: u32,
        /// Where the settled beds are cached (default:
        /// $XDG_CACHE_HOME/talus/bench-beds or ~/.cache/talus/bench-beds).
        #[arg(long)]
        beds: Option<PathBuf>,
        /// The engine that settles a bed not yet cached (gpu where the CPU
        /// would take too long).
        #[arg(long, value_enum, default_value = "cpu")]
        bed_engine: BedEngine,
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
    /// Cases of one's own: `talus case new NAME --scenario FILE`.
    Case {
        #[command(subcommand)]
        action: CaseAction,
    },
    /// A case's thresholds table: `talus thresholds suggest NAME`.
    Thresholds {
        #[command(subcommand)]
        action: ThresholdsAction,
    },
}

#[derive(Subcommand)]
enum CaseAction {
    /// Make the case folder NAME/ (the scenario, and its sphere file) under
    /// the references folder, and a thresholds.toml there if it has none.
    New {
        name: String,
        #[arg(long)]
        scenario: PathBuf,
        /// The references folder (default: $TALUS_REFERENCES, else
        /// ./reference/).
        #[arg(long)]
        references: Option<PathBuf>,
    },
}

#[derive(Subcommand)]
enum ThresholdsAction {
    /// Propose a case's thresholds table from its stored references'
    /// own statistics, each number commented with its derivation.
    Suggest {
        name: String,
        #[arg(long)]
        references: Option<PathBuf>,
        /// Append the table to the folder's thresholds.toml (refused if the
        /// case has one) instead of printing it only.
        #[arg(long)]
        write: bool,
    },
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum CodeChoice {
    Liggghts,
    Yade,
    All,
}

#[derive(Clone, Copy, PartialEq, Eq, ValueEnum)]
enum BedEngine {
    Cpu,
    Gpu,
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
            Command::Export {
                scenario,
                to,
                out,
                np,
                realization,
            } => export(&scenario, to, &out, np as usize, realization),
            Command::Reference {
                case,
                suite,
                code,
                np,
                realization,
                jobs,
                references,
                realizations,
                import,
            } => reference(commands::ReferenceRun {
                import: import.as_deref(),
                case: case.as_deref(),
                suite,
                references: references.as_deref(),
                choice: code,
                np,
                only: realization,
                realizations,
                jobs,
            }),
            Command::Report { dir, history } => report(&dir, history.as_deref()),
            Command::Devices => devices(),
            Command::Case {
                action:
                    CaseAction::New {
                        name,
                        scenario,
                        references,
                    },
            } => case_new(&name, &scenario, references.as_deref()),
            Command::Thresholds {
                action:
                    ThresholdsAction::Suggest {
                        name,
                        references,
                        write,
                    },
            } => thresholds_suggest(&name, references.as_deref(), write),
            Command::Bench {
                engines,
                regime,
                n,
                grid,
                psd,
                steps,
                out,
                threads,
                skin,
                repeat,
                beds,
                bed_engine,
            } => bench(
                &benchmark::BenchPlan {
                    engines,
                    regimes: regime,
                    sizes: n,
                    psds: psd,
                    grids: grid,
                    steps,
                    skin_per_max_radius: skin,
                    cpu_threads: if threads.is_empty() { vec![0] } else { threads },
                    repeat,
                    bed_cache: beds.unwrap_or_else(benchmark::default_bed_cache),
                    bed_maker: match bed_engine {
                        BedEngine::Cpu => BenchEngine::Cpu,
                        BedEngine::Gpu => BenchEngine::Gpu,
                    },
                },
                out.as_deref(),
            ),
            Command::Validate(_) | Command::Sensitivity(_) | Command::Run { .. } => {
                unreachable!("validate and run have their own exit codes")
            }
        }
    }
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
