//! A reference code run on a scenario: exported to a temporary folder, its
//! output followed and parsed, its failure told by its own message.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Instant;

use super::read::read;
use super::store::store;
use super::{reference_dir, ReferenceMeta, Storage};
use crate::error::{Error, Result};
use crate::record::RunRecord;
use crate::refcodes::{liggghts, state, yade, Code};
use crate::scenario::Scenario;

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
            // `np` is YADE's OpenMP threads.
            let threads = format!("-j{}", np.max(1));
            c.args(["-n", "-x", &threads, yade::SCRIPT])
                .env("HOME", &home)
                .env("TALUS_EXPORT_DIR", dir);
            (c, format!("yade -n -x {threads} {}", yade::SCRIPT))
        }
    };
    // Open MPI keeps a session folder under TMPDIR; several LIGGGHTS
    // started at once on one machine (the tests, `reference --jobs`) race
    // on the shared one and one may abort before MPI_INIT completes (Open
    // MPI issue 8510): each run gets its own.
    if code == Code::Liggghts {
        let tmp = dir.join("tmp");
        std::fs::create_dir_all(&tmp).map_err(|e| Error::io(&tmp, e))?;
        command.env("TMPDIR", &tmp);
    }
    let started = Instant::now();
    let mut attempt = 1;
    let Followed {
        tail, mut version, ..
    } = loop {
        let run = follow(&mut command, dir, code, &program, progress)?;
        let (status, tail) = (run.status, &run.tail);
        let finished = status.success()
            && (code != Code::Yade || tail.iter().any(|l| l.trim() == "talus-done"));
        if finished {
            break run;
        }
        let errors = std::fs::read_to_string(dir.join(STDERR)).unwrap_or_default();
        let lines: Vec<&str> = tail
            .iter()
            .map(String::as_str)
            .chain(errors.lines())
            .collect();
        // A start-up failure of MPI itself, before the input is read, says
        // nothing about the input: tried once more.
        if attempt == 1 && code == Code::Liggghts && mpi_start_failed(&lines) {
            attempt += 1;
            continue;
        }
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
    };
    let wall_time_s = started.elapsed().as_secs_f64();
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
        Code::Liggghts => super::liggghts_loop_time_s(
            &std::fs::read_to_string(dir.join("log.liggghts")).unwrap_or_default(),
        ),
        Code::Yade => tail
            .iter()
            .find_map(|l| l.strip_prefix("talus-loop-time ")?.trim().parse().ok()),
    };
    let device = if np > 1 && code == Code::Yade {
        format!("{np} threads")
    } else if np > 1 {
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
    let meta = ReferenceMeta::of_run(
        scenario,
        code,
        version,
        shown,
        std::time::SystemTime::now(),
        wall_time_s,
        loop_time_s,
    );
    Ok((record, meta))
}

/// The file a run's standard error goes to, in its folder.
const STDERR: &str = "stderr.txt";

/// Runs `command` in `dir` to its end, its output followed (progress, the
/// last 40 lines kept); a stop asked for ends it at once.
fn follow(
    command: &mut Command,
    dir: &Path,
    code: Code,
    program: &Path,
    progress: &dyn Fn(u64),
) -> Result<Followed> {
    let stderr_path = dir.join(STDERR);
    let stderr = std::fs::File::create(&stderr_path).map_err(|e| Error::io(&stderr_path, e))?;
    let mut child = command
        .current_dir(dir)
        .stdout(Stdio::piped())
        .stderr(stderr)
        .spawn()
        .map_err(|e| tool_error(code, format!("cannot start {}: {e}", program.display())))?;
    let mut tail: Vec<String> = Vec::new();
    let mut version = String::new();
    // The output is read on a thread of its own, so that a stop asked for
    // (Ctrl-C, SIGTERM) ends the reference code at once, and the caller's
    // temporary folder goes with it.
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
    Ok(Followed {
        status,
        tail,
        version,
    })
}

/// How a run ended: its status, its last 40 lines of output, and
/// LIGGGHTS' version line.
struct Followed {
    status: std::process::ExitStatus,
    tail: Vec<String>,
    version: String,
}

/// Open MPI's own start-up failed (its session folder, its runtime), as
/// its messages say, before LIGGGHTS read any input.
fn mpi_start_failed(lines: &[&str]) -> bool {
    lines.iter().any(|l| {
        l.contains("before MPI_INIT completed")
            || l.contains("orte_init failed")
            || l.contains("ompi_rte_init failed")
    }) && !lines.iter().any(|l| l.trim_start().starts_with("ERROR"))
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
    crate::refcodes::script_text::comment(line)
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

    #[test]
    fn only_mpis_own_start_up_failure_is_tried_again() {
        let start_up = [
            "*** An error occurred in MPI_Init",
            "[vm:18846] Local abort before MPI_INIT completed completed successfully, but am not able to aggregate error messages, and not able to guarantee that all other processes were killed!",
        ];
        assert!(mpi_start_failed(&start_up));
        // LIGGGHTS refusing the input aborts through MPI too, after it.
        let refused = [
            "ERROR: Illegal fix wall/gran command (../fix_wall_gran.cpp:200)",
            "MPI_ABORT was invoked on rank 0",
        ];
        assert!(!mpi_start_failed(&refused));
    }
}
