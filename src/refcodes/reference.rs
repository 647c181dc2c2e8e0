//! Stored references: running a reference code on a scenario
//! (`talus reference`), the files kept in `reference/<case>/<code>/`, and
//! reading them back, refusing any that is stale (made from another scenario
//! or other initial spheres) or malformed.
//!
//! Kept files: `series.csv` (talus's columns), `final.csv` (sphere CSV with
//! ids), `trajectories.csv` when the scenario tracks spheres, `meta.toml`.
//!
//! A deterministic case keeps one run per code in `<case>/<code>/`. An
//! ensemble case (`realizations = K` in thresholds.toml) keeps realization
//! k in `<case>/<code>/rKK/`, with `series.csv.gz` and `final.csv.gz`
//! (gzip, the same CSV inside): K runs of every code must fit the
//! repository.

use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use serde::{Deserialize, Serialize};

use super::{liggghts, state, yade, Code};
use crate::error::{Error, InputError, Location, Result};
use crate::io::sha256_hex;
use crate::output;
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;
use crate::record::Sample;
use crate::record::{RunRecord, Snapshot, TrajectoryPoint};
use crate::scenario::Scenario;
use crate::spheres;

/// Provenance of a stored reference (`meta.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReferenceMeta {
    pub code: String,
    pub version: String,
    pub command: String,
    /// UTC, RFC 3339.
    pub date: String,
    pub wall_time_s: f64,
    /// Time in the time-stepping loop alone (LIGGGHTS' "Loop time", YADE's
    /// O.run), without start-up and input: what `talus bench` compares.
    #[serde(default)]
    pub loop_time_s: Option<f64>,
    pub steps: u64,
    pub dt_s: f64,
    pub spheres: usize,
    pub scenario_sha256: String,
    pub initial_csv_sha256: String,
    /// SHA-256 of the two hashes above: what staleness is judged by.
    pub setup_sha256: String,
    pub talus_version: String,
    /// SHA-256 of each stored file (series.csv, final.csv, and
    /// trajectories.csv when kept), so a file that `talus reference` did
    /// not write (e.g. a talus run's, into this folder) is refused.
    #[serde(default)]
    pub files_sha256: std::collections::BTreeMap<String, String>,
    /// Which realization of the case's setup this run is (see
    /// `scenario::realization`).
    #[serde(default)]
    pub realization: u32,
}

/// How a case's references are kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Storage {
    /// One run per code, plain CSV, in `<case>/<code>/`.
    Single,
    /// Realization k in `<case>/<code>/rKK/`, gzip-compressed CSV.
    Ensemble,
}

impl Storage {
    pub fn of(realizations: u32) -> Storage {
        if realizations > 1 {
            Storage::Ensemble
        } else {
            Storage::Single
        }
    }

    /// The stored name of `series.csv` or `final.csv`.
    fn file_name(self, csv: &str) -> String {
        match self {
            Storage::Single => csv.to_string(),
            Storage::Ensemble => format!("{csv}.gz"),
        }
    }
}

/// The files a stored reference must list with their hashes (before the
/// storage's compression suffix).
const REQUIRED_FILES: [&str; 2] = ["series.csv", "final.csv"];

/// The fingerprint of a scenario and the spheres it starts from.
pub fn setup_sha256(scenario: &Scenario) -> (String, String, String) {
    let initial = sha256_hex(&output::initial_csv_bytes(scenario));
    let setup = sha256_hex(format!("{}\n{initial}\n", scenario.file_sha256).as_bytes());
    (scenario.file_sha256.clone(), initial, setup)
}

/// `reference/<case>/<code>/` for a scenario at `reference/<case>/scenario.toml`
/// (and `.../<code>/rKK/` for realization k of an ensemble).
pub fn reference_dir(scenario: &Scenario, code: Code, storage: Storage) -> PathBuf {
    let dir = code_dir(scenario, code);
    match storage {
        Storage::Single => dir,
        Storage::Ensemble => dir.join(crate::scenario::realization::folder_name(
            scenario.realization,
        )),
    }
}

/// `reference/<case>/<code>/`.
pub fn code_dir(scenario: &Scenario, code: Code) -> PathBuf {
    scenario
        .path
        .parent()
        .unwrap_or(Path::new("."))
        .join(code.name())
}

/// After every realization of an ensemble was stored: removes what a
/// different design left in `<case>/<code>/` (the files of a single run,
/// realizations from K on), so the folder holds exactly the K runs.
pub fn prune_ensemble(scenario: &Scenario, code: Code, realizations: u32) -> Result<Vec<PathBuf>> {
    let dir = code_dir(scenario, code);
    let mut removed = Vec::new();
    for name in ["meta.toml", "series.csv", "final.csv", "trajectories.csv"] {
        let file = dir.join(name);
        if file.is_file() {
            std::fs::remove_file(&file).map_err(|e| Error::io(&file, e))?;
            removed.push(file);
        }
    }
    for k in realizations..crate::scenario::realization::MAX_REALIZATIONS {
        let folder = dir.join(crate::scenario::realization::folder_name(k));
        if folder.join("meta.toml").is_file() {
            std::fs::remove_dir_all(&folder).map_err(|e| Error::io(&folder, e))?;
            removed.push(folder);
        }
    }
    Ok(removed)
}

/// Runs one code on a scenario and stores the result beside the scenario.
/// The new files replace the old ones only once all are written.
pub fn run_and_store(
    scenario: &Scenario,
    code: Code,
    np: usize,
    storage: Storage,
    progress: &dyn Fn(u64),
) -> Result<(RunRecord, ReferenceMeta)> {
    let (record, meta) = run_code(scenario, code, np, progress)?;
    store(
        &reference_dir(scenario, code, storage),
        &record,
        &meta,
        storage,
    )?;
    Ok((record, meta))
}

/// Exports a scenario, runs one code on it in a temporary folder and parses
/// its output; nothing is stored.
pub fn run_code(
    scenario: &Scenario,
    code: Code,
    np: usize,
    progress: &dyn Fn(u64),
) -> Result<(RunRecord, ReferenceMeta)> {
    let program = locate(code)?;
    let work = tempfile::Builder::new()
        .prefix(&format!("talus-{}-", code.name()))
        .tempdir()
        .map_err(|e| Error::io(&std::env::temp_dir(), e))?;
    let dir = work.path();
    let (mut command, shown) = match code {
        Code::Liggghts => {
            liggghts::export(scenario, dir)?;
            // The command as run; it is shown (and kept in meta.toml) with
            // programs by name.
            let mut argv: Vec<String> = Vec::new();
            // LIGGGHTS prints its errors to a buffered stdout, then aborts
            // through MPI, which loses the message: line-buffer it.
            if let Ok(stdbuf) = locate_program("stdbuf", "coreutils") {
                argv.extend([stdbuf.display().to_string(), "-oL".to_string()]);
            }
            if np > 1 {
                let mpirun = locate_program("mpirun", "openmpi-bin")?;
                argv.extend([mpirun.display().to_string(), "--allow-run-as-root".into()]);
                argv.extend(["-np".to_string(), np.to_string()]);
            }
            argv.push(program.display().to_string());
            argv.extend(["-in", liggghts::SCRIPT, "-log", "log.liggghts"].map(String::from));
            let mut c = Command::new(&argv[0]);
            c.args(&argv[1..]);
            let shown = argv
                .iter()
                .map(|a| match Path::new(a).file_name() {
                    Some(name) if a.starts_with('/') => name.to_string_lossy().into_owned(),
                    _ => a.clone(),
                })
                .collect::<Vec<_>>()
                .join(" ");
            (c, shown)
        }
        Code::Yade => {
            yade::export(scenario, dir)?;
            let home = dir.join("home");
            std::fs::create_dir_all(&home).map_err(|e| Error::io(&home, e))?;
            let mut c = Command::new(&program);
            c.args(["-n", "-x", "-j1", yade::SCRIPT])
                .env("HOME", &home)
                .env("TALUS_EXPORT_DIR", dir);
            (c, format!("yade -n -x -j1 {}", yade::SCRIPT))
        }
    };
    let stderr_path = dir.join("stderr.txt");
    let stderr = std::fs::File::create(&stderr_path).map_err(|e| Error::io(&stderr_path, e))?;
    let started = Instant::now();
    let mut child = command
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .map_err(|e| tool_error(code, format!("cannot start {}: {e}", program.display())))?;
    let mut tail: Vec<String> = Vec::new();
    let mut version = String::new();
    // The output is read on a thread of its own, so that a stop asked for
    // (Ctrl-C, SIGTERM) ends the reference code at once, and this
    // function's temporary folder goes with it.
    let stdout = child.stdout.take().expect("piped");
    let (lines, received) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in BufReader::new(stdout).lines() {
            if lines.send(line.unwrap_or_default()).is_err() {
                break;
            }
        }
    });
    let stopped = || Error::Interrupted {
        what: format!("{} stopped, its temporary folder removed", code.name()),
        fix: "run `talus reference` again".into(),
    };
    loop {
        if crate::interrupt::requested() {
            let _ = child.kill();
            let _ = child.wait();
            return Err(stopped());
        }
        let line = match received.recv_timeout(std::time::Duration::from_millis(100)) {
            Ok(line) => line,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => continue,
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
        };
        if let Some(step) = progress_step(code, &line) {
            progress(step);
        }
        if version.is_empty() && line.starts_with("LIGGGHTS (Version") {
            version = line.trim().to_string();
        }
        tail.push(line);
        if tail.len() > 40 {
            tail.remove(0);
        }
    }
    let status = child.wait().map_err(|e| tool_error(code, e.to_string()))?;
    // The same signal may have reached the reference code (a terminal's
    // Ctrl-C goes to the whole process group) and ended it first.
    if crate::interrupt::requested() {
        return Err(stopped());
    }
    let wall_time_s = started.elapsed().as_secs_f64();
    let finished =
        status.success() && (code != Code::Yade || tail.iter().any(|l| l.trim() == "talus-done"));
    if !finished {
        let errors = std::fs::read_to_string(&stderr_path).unwrap_or_default();
        let lines: Vec<&str> = tail
            .iter()
            .map(String::as_str)
            .chain(errors.lines())
            .collect();
        return Err(Error::Tool {
            program: code.binary().to_string(),
            message: format!(
                "`{shown}` failed ({status}): {}",
                refusal_line(code, &lines)
            ),
            fix: format!(
                "{} refused the exported input: fix what its message names in the scenario, or, if the scenario is right, report it as a bug of talus's {} export",
                code.name(),
                code.name()
            ),
        });
    }
    let (dump_file, dumps) = match code {
        Code::Liggghts => {
            let file = dir.join(liggghts::DUMP);
            let text = read(&file)?;
            let dumps = liggghts::parse_dump(&file, &text, scenario)?;
            (file, dumps)
        }
        Code::Yade => {
            let file = dir.join(yade::STATES);
            let text = read(&file)?;
            let dumps = yade::parse_states(&file, &text, scenario)?;
            version = yade_version(&program);
            (file, dumps)
        }
    };
    let loop_time_s = match code {
        // One "Loop time of T on P procs for K steps" per `run` command.
        Code::Liggghts => {
            let log = std::fs::read_to_string(dir.join("log.liggghts")).unwrap_or_default();
            let times: Vec<f64> = log
                .lines()
                .filter_map(|l| {
                    l.strip_prefix("Loop time of ")?
                        .split_whitespace()
                        .next()?
                        .parse()
                        .ok()
                })
                .collect();
            (!times.is_empty()).then(|| times.iter().sum())
        }
        Code::Yade => tail
            .iter()
            .find_map(|l| l.strip_prefix("talus-loop-time ")?.trim().parse().ok()),
    };
    let device = if np > 1 {
        format!("{np} MPI ranks")
    } else {
        "1 core".to_string()
    };
    let record = state::record_from_states(
        scenario,
        dumps,
        &dump_file,
        code.name(),
        &device,
        wall_time_s,
    )?;
    let (scenario_sha256, initial_csv_sha256, setup) = setup_sha256(scenario);
    let meta = ReferenceMeta {
        code: code.name().to_string(),
        version,
        command: shown,
        date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        wall_time_s,
        loop_time_s,
        steps: scenario.run.steps,
        dt_s: scenario.run.dt_s,
        spheres: scenario.spheres.len(),
        scenario_sha256,
        initial_csv_sha256,
        setup_sha256: setup,
        talus_version: env!("CARGO_PKG_VERSION").to_string(),
        // Filled by `store`, from the files as written.
        files_sha256: Default::default(),
        realization: scenario.realization,
    };
    Ok((record, meta))
}

/// The reference code's own message from its output: LIGGGHTS' `ERROR`
/// line, the last line of a Python traceback for YADE, or else the last
/// line it printed; on one line.
fn refusal_line(code: Code, lines: &[&str]) -> String {
    let found = match code {
        Code::Liggghts => lines.iter().find(|l| l.trim_start().starts_with("ERROR")),
        Code::Yade => lines
            .iter()
            .rev()
            .find(|l| l.contains("Error") || l.contains("Exception")),
    };
    let line = found
        .or_else(|| lines.iter().rev().find(|l| !l.trim().is_empty()))
        .map_or("(it printed nothing)", |l| l.trim());
    super::script_text::comment(line)
}

fn progress_step(code: Code, line: &str) -> Option<u64> {
    match code {
        // Thermo rows: "step atoms ke".
        Code::Liggghts => {
            let mut fields = line.split_whitespace();
            let step = fields.next()?.parse().ok()?;
            (fields.count() == 2).then_some(step)
        }
        Code::Yade => line.strip_prefix("talus-step ")?.trim().parse().ok(),
    }
}

fn yade_version(program: &Path) -> String {
    Command::new(program)
        .arg("--version")
        .env("HOME", std::env::temp_dir())
        .output()
        .ok()
        .and_then(|o| {
            String::from_utf8_lossy(&o.stdout)
                .lines()
                .find(|l| l.to_ascii_lowercase().contains("yade"))
                .map(|l| l.trim().to_string())
        })
        .unwrap_or_else(|| "yade (version unknown)".to_string())
}

fn tool_error(code: Code, message: String) -> Error {
    Error::Tool {
        program: code.binary().to_string(),
        message,
        fix: format!(
            "check that `{}` runs; reinstall with `apt-get install -y {}`",
            code.binary(),
            code.package()
        ),
    }
}

/// The binary of a reference code on PATH, or an error with the apt-get line.
pub fn locate(code: Code) -> Result<PathBuf> {
    locate_program(code.binary(), code.package())
}

fn locate_program(binary: &str, package: &str) -> Result<PathBuf> {
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join(binary))
        .find(|p| p.is_file())
        .ok_or_else(|| Error::Tool {
            program: binary.to_string(),
            message: "not found on PATH".to_string(),
            fix: format!("install it: sudo apt-get install -y {package}"),
        })
}

/// A file's text; a `.gz` file is decompressed.
fn read(file: &Path) -> Result<String> {
    if file.extension().is_some_and(|e| e == "gz") {
        let bytes = std::fs::read(file).map_err(|e| Error::io(file, e))?;
        let mut text = String::new();
        std::io::Read::read_to_string(&mut flate2::read::GzDecoder::new(&bytes[..]), &mut text)
            .map_err(|e| {
                Error::Input(InputError::new(
                    file,
                    Location::File,
                    format!("is not a readable gzip of a CSV: {e}"),
                    "restore the file, or run `talus reference` again",
                ))
            })?;
        return Ok(text);
    }
    std::fs::read_to_string(file).map_err(|e| Error::io(file, e))
}

/// Writes the files into `<dir>.partial`, then swaps the folder into place.
fn store(dir: &Path, record: &RunRecord, meta: &ReferenceMeta, storage: Storage) -> Result<()> {
    let name = dir
        .file_name()
        .map(|n| n.to_string_lossy())
        .unwrap_or_default();
    let staging = dir.with_file_name(format!(".{name}.partial"));
    let old = dir.with_file_name(format!(".{name}.old"));
    for d in [&staging, &old] {
        if d.exists() {
            std::fs::remove_dir_all(d).map_err(|e| Error::io(d, e))?;
        }
    }
    std::fs::create_dir_all(&staging).map_err(|e| Error::io(&staging, e))?;
    let mut final_csv = Vec::new();
    spheres::write_csv(&mut final_csv, &record.final_state.spheres)
        .map_err(|e| Error::io(&staging, e))?;
    let mut meta = meta.clone();
    for (csv, bytes) in [
        ("series.csv", output::series_csv_bytes(&record.samples)),
        ("final.csv", final_csv),
    ] {
        let name = storage.file_name(csv);
        let bytes = match storage {
            Storage::Single => bytes,
            Storage::Ensemble => gzip(&bytes),
        };
        let file = staging.join(&name);
        crate::io::write_atomically(&file, |w| w.write_all(&bytes))?;
        meta.files_sha256.insert(name, sha256_hex(&bytes));
    }
    if !record.trajectories.is_empty() {
        let file = staging.join("trajectories.csv");
        output::write_trajectories(&file, &record.trajectories)?;
        let bytes = std::fs::read(&file).map_err(|e| Error::io(&file, e))?;
        meta.files_sha256
            .insert("trajectories.csv".to_string(), sha256_hex(&bytes));
    }
    let text = toml::to_string(&meta).expect("reference metadata serialises");
    crate::io::write_atomically(&staging.join("meta.toml"), |w| w.write_all(text.as_bytes()))?;
    if dir.exists() {
        std::fs::rename(dir, &old).map_err(|e| Error::io(dir, e))?;
    }
    std::fs::rename(&staging, dir).map_err(|e| Error::io(dir, e))?;
    if old.exists() {
        std::fs::remove_dir_all(&old).map_err(|e| Error::io(&old, e))?;
    }
    Ok(())
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    encoder.write_all(bytes).expect("writing to memory");
    encoder.finish().expect("writing to memory")
}

/// A stored reference, read back as a run record.
#[derive(Debug, Clone)]
pub struct Reference {
    pub meta: ReferenceMeta,
    pub record: RunRecord,
}

/// Reads `reference/<case>/<code>/` for `scenario`. A reference made from
/// another scenario file or other initial spheres is refused as stale, and
/// every malformed or truncated file is named with its line.
pub fn load(scenario: &Scenario, code: Code) -> Result<Reference> {
    load_in(scenario, code, Storage::Single)
}

/// As `load`, for the case's storage (realization k of an ensemble is the
/// scenario's realization).
pub fn load_in(scenario: &Scenario, code: Code, storage: Storage) -> Result<Reference> {
    let dir = reference_dir(scenario, code, storage);
    let again = rerun(scenario, code, storage);
    let meta_file = dir.join("meta.toml");
    if !meta_file.is_file() {
        return Err(Error::Input(InputError::new(
            &meta_file,
            Location::File,
            match storage {
                Storage::Single => format!(
                    "no stored {} reference for {} (its meta.toml is missing)",
                    code.name(),
                    scenario.path.display()
                ),
                Storage::Ensemble => format!(
                    "no stored {} reference of realization {} for {} (its meta.toml is missing)",
                    code.name(),
                    scenario.realization,
                    scenario.path.display()
                ),
            },
            again.clone(),
        )));
    }
    let text = read(&meta_file)?;
    let meta: ReferenceMeta = toml::from_str(&text).map_err(|e| {
        Error::Input(crate::error::toml_error(
            &meta_file,
            &text,
            &e,
            "restore the file, or run `talus reference` again",
        ))
    })?;
    check_provenance(&dir, &meta_file, &meta, code, &again)?;
    let (_, _, setup) = setup_sha256(scenario);
    if meta.setup_sha256 != setup {
        return Err(Error::Input(InputError::key(
            &meta_file,
            "setup_sha256",
            format!(
                "stale: this {} reference was made from another version of {} or other initial spheres",
                code.name(),
                scenario.path.display()
            ),
            again.clone(),
        )));
    }
    if meta.realization != scenario.realization {
        return Err(Error::Input(InputError::key(
            &meta_file,
            "realization",
            format!(
                "says realization {}, but this folder holds realization {}",
                meta.realization, scenario.realization
            ),
            again,
        )));
    }
    let series_file = dir.join(storage.file_name("series.csv"));
    let samples = read_series(&series_file)?;
    let final_spheres = read_spheres_with_ids(
        &dir.join(storage.file_name("final.csv")),
        scenario.spheres.len(),
    )?;
    let trajectory_file = dir.join("trajectories.csv");
    let trajectories = if trajectory_file.exists() {
        read_trajectories(&trajectory_file)?
    } else {
        Vec::new()
    };
    let last_t = samples.last().map_or(0.0, |s| s.t_s);
    let end_t = scenario.duration_s();
    if (last_t - end_t).abs() > 0.5 * scenario.run.dt_s {
        return Err(Error::Input(InputError::new(
            &series_file,
            Location::File,
            format!("ends at t = {last_t} s, the scenario at {end_t} s"),
            "the series is truncated: run `talus reference` again",
        )));
    }
    check_hashes(&dir, &meta_file, &meta, storage, &again)?;
    let record = RunRecord {
        engine: meta.code.clone(),
        device: meta.command.clone(),
        samples,
        snapshots: Vec::new(),
        final_state: Snapshot {
            step: meta.steps,
            t_s: end_t,
            spheres: final_spheres,
        },
        trajectories,
        steps: meta.steps,
        wall_time_s: meta.wall_time_s,
    };
    Ok(Reference { meta, record })
}

/// The command that stores the reference of the case above `dir` again.
fn rerun(scenario: &Scenario, code: Code, storage: Storage) -> String {
    let case = scenario.path.parent().unwrap_or(Path::new("."));
    match storage {
        Storage::Single => format!(
            "run `talus reference {} --code {}`",
            case.display(),
            code.name()
        ),
        Storage::Ensemble => format!(
            "run `talus reference {} --code {} --realization {}`",
            case.display(),
            code.name(),
            scenario.realization
        ),
    }
}

/// Refuses a reference folder whose files are not those `talus reference`
/// stored for `code`: another code named in meta.toml, a talus run's
/// run.toml beside them.
fn check_provenance(
    dir: &Path,
    meta_file: &Path,
    meta: &ReferenceMeta,
    code: Code,
    again: &str,
) -> Result<()> {
    let refuse = |key: &str, message: String| {
        Err(Error::Input(InputError::key(
            meta_file,
            key,
            message,
            again.to_string(),
        )))
    };
    if meta.code != code.name() {
        return refuse(
            "code",
            format!(
                "says {:?}, but this is the {} reference folder",
                meta.code,
                code.name()
            ),
        );
    }
    if dir.join("run.toml").exists() {
        return Err(Error::Input(InputError::new(
            &dir.join("run.toml"),
            Location::File,
            "a talus run wrote into this reference folder: its files are talus's, not the reference code's",
            again,
        )));
    }
    Ok(())
}

/// After the files parsed (so a damaged one is named with its line):
/// refuses any whose SHA-256 is not the one meta.toml recorded.
fn check_hashes(
    dir: &Path,
    meta_file: &Path,
    meta: &ReferenceMeta,
    storage: Storage,
    again: &str,
) -> Result<()> {
    let refuse = |message: String| {
        Err(Error::Input(InputError::key(
            meta_file,
            "files_sha256",
            message,
            again.to_string(),
        )))
    };
    if let Some(missing) = REQUIRED_FILES
        .iter()
        .map(|f| storage.file_name(f))
        .find(|f| !meta.files_sha256.contains_key(f))
    {
        return refuse(format!(
            "lists no hash of {missing} (a reference stored by an older talus, or edited)"
        ));
    }
    for (name, expected) in &meta.files_sha256 {
        let file = dir.join(name);
        let bytes = std::fs::read(&file).map_err(|e| Error::io(&file, e))?;
        if &sha256_hex(&bytes) != expected {
            return refuse(format!(
                "{name} is not the file `talus reference` stored (its SHA-256 differs)"
            ));
        }
    }
    Ok(())
}

/// Rows of a CSV with exactly `header`, as numbers, with their line numbers.
fn numeric_rows(file: &Path, header: &[&str]) -> Result<Vec<(u64, Vec<f64>)>> {
    let text = read(file)?;
    let bad = |line: u64, message: String| {
        Error::Input(InputError::line(
            file,
            line,
            message,
            "the file is truncated or edited: restore it, or run `talus reference` again",
        ))
    };
    if !text.ends_with('\n') {
        return Err(bad(
            text.lines().count() as u64,
            "the last line is cut off".into(),
        ));
    }
    let mut lines = text.lines().enumerate().map(|(k, l)| (k as u64 + 1, l));
    let expected = header.join(",");
    match lines.next() {
        Some((_, h)) if h == expected => {}
        Some((k, h)) => return Err(bad(k, format!("header `{h}`, expected `{expected}`"))),
        None => return Err(bad(1, "the file is empty".into())),
    }
    let mut rows = Vec::new();
    for (k, line) in lines {
        let fields: Vec<&str> = line.split(',').collect();
        if fields.len() != header.len() {
            return Err(bad(
                k,
                format!("{} fields, expected {}", fields.len(), header.len()),
            ));
        }
        let mut values = Vec::with_capacity(fields.len());
        for (f, name) in fields.iter().zip(header) {
            let v: f64 = f
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| bad(k, format!("column `{name}`: `{f}` is not a finite number")))?;
            values.push(v);
        }
        rows.push((k, values));
    }
    if rows.is_empty() {
        return Err(bad(2, "no rows below the header".into()));
    }
    Ok(rows)
}

pub fn read_series(file: &Path) -> Result<Vec<Sample>> {
    Ok(numeric_rows(file, &Sample::HEADER)?
        .into_iter()
        .map(|(_, v)| Sample {
            t_s: v[0],
            ke_trans_j: v[1],
            ke_rot_j: v[2],
            pe_grav_j: v[3],
            e_elastic_j: v[4],
            n_contacts: v[5] as u64,
            n_wall_contacts: v[6] as u64,
            overlap_max_rel: v[7],
            discharged_kg: v[8],
            n_spheres: v[9] as u64,
            n_lost: v[10] as u64,
        })
        .collect())
}

fn sphere_of(v: &[f64]) -> Sphere {
    Sphere {
        position_m: Vec3::new(v[0], v[1], v[2]),
        radius_m: v[3],
        velocity_m_s: Vec3::new(v[4], v[5], v[6]),
        angular_velocity_rad_s: Vec3::new(v[7], v[8], v[9]),
    }
}

fn id_of(file: &Path, line: u64, v: f64, n: usize) -> Result<usize> {
    if v.fract() != 0.0 {
        return Err(Error::Input(InputError::line(
            file,
            line,
            format!("id {v} is not a whole number"),
            "restore the file, or run `talus reference` again",
        )));
    }
    state::check_id(file, line, v as i64, n)
}

pub fn read_spheres_with_ids(file: &Path, n: usize) -> Result<Vec<(usize, Sphere)>> {
    numeric_rows(file, &spheres::HEADER)?
        .into_iter()
        .map(|(k, v)| Ok((id_of(file, k, v[0], n)?, sphere_of(&v[1..]))))
        .collect()
}

pub fn read_trajectories(file: &Path) -> Result<Vec<TrajectoryPoint>> {
    let mut header = vec!["t_s"];
    header.extend(spheres::HEADER);
    numeric_rows(file, &header)?
        .into_iter()
        .map(|(k, v)| {
            Ok(TrajectoryPoint {
                t_s: v[0],
                id: id_of(file, k, v[1], usize::MAX)?,
                sphere: sphere_of(&v[2..]),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_run_is_told_by_the_codes_own_message() {
        let liggghts = [
            "LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0)",
            "Reading data file ...",
            "ERROR: More than one wall of type 'mesh' is not supported (../fix_wall_gran.cpp:123)",
            "--------------------------------------------------------------------------",
            "MPI_ABORT was invoked on rank 0",
        ];
        assert_eq!(
            refusal_line(Code::Liggghts, &liggghts),
            "ERROR: More than one wall of type 'mesh' is not supported (../fix_wall_gran.cpp:123)"
        );
        let yade = [
            "Welcome to Yade 2023.02a",
            "Traceback (most recent call last):",
            "  File \"talus_yade.py\", line 40, in <module>",
            "FileNotFoundError: [Errno 2] No such file or directory: 'wall_3.csv'",
        ];
        assert!(refusal_line(Code::Yade, &yade).starts_with("FileNotFoundError"));
        assert_eq!(
            refusal_line(Code::Yade, &["", "last words\u{1b}[0m", ""]),
            "last words?[0m"
        );
        assert_eq!(refusal_line(Code::Liggghts, &[]), "(it printed nothing)");
    }
}
