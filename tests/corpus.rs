//! The malformed-input corpus (tests/corpus/cases.toml): every case exits
//! with status 2 and one message naming the file and the line or key, with
//! a fix; nothing panics and nothing is written. The outcome of every case
//! is listed in target/corpus-outcomes.md.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde::Deserialize;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Corpus {
    case: Vec<Case>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Case {
    name: String,
    base: String,
    #[serde(default = "default_command")]
    command: String,
    #[serde(default)]
    file: Option<String>,
    #[serde(default)]
    edit: Vec<(String, String)>,
    #[serde(default)]
    write: BTreeMap<String, String>,
    #[serde(default)]
    truncate_bytes: Option<usize>,
    /// Files (relative to the case folder) removed after the edits.
    #[serde(default)]
    remove: Vec<String>,
    /// Replaces the command's arguments (after `talus`).
    #[serde(default)]
    args: Option<Vec<String>>,
    /// Appended to the command's arguments.
    #[serde(default)]
    extra_args: Vec<String>,
    expect: Vec<String>,
    /// Text the message must not hold (e.g. a cause said twice).
    #[serde(default)]
    absent: Vec<String>,
}

fn default_command() -> String {
    "run".to_string()
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for entry in std::fs::read_dir(from).unwrap() {
        let entry = entry.unwrap();
        let target = to.join(entry.file_name());
        if entry.file_type().unwrap().is_dir() {
            copy_dir(&entry.path(), &target);
        } else {
            std::fs::copy(entry.path(), target).unwrap();
        }
    }
}

/// Lays the case out in `dir` and returns the command to run there.
fn prepare(case: &Case, dir: &Path) -> Command {
    let reference = common::repo().join("reference");
    let mut command = Command::new(env!("CARGO_BIN_EXE_talus"));
    command.current_dir(dir);
    let args: Vec<&str>;
    let default_file = match case.command.as_str() {
        "run" | "run-gpu" | "check" | "export-liggghts" | "export-yade" => {
            copy_dir(&reference.join(&case.base), dir);
            args = match case.command.as_str() {
                "run" => vec!["run", "--engine", "cpu", "--out", "out", "scenario.toml"],
                "run-gpu" => vec!["run", "--engine", "gpu", "--out", "out", "scenario.toml"],
                "check" => vec!["check", "scenario.toml"],
                "export-liggghts" => vec![
                    "export",
                    "scenario.toml",
                    "--to",
                    "liggghts",
                    "--out",
                    "out",
                ],
                _ => vec!["export", "scenario.toml", "--to", "yade", "--out", "out"],
            };
            "scenario.toml"
        }
        "validate" => {
            copy_dir(
                &reference.join(&case.base),
                &dir.join("refs").join(&case.base),
            );
            std::fs::copy(
                reference.join("thresholds.toml"),
                dir.join("refs/thresholds.toml"),
            )
            .unwrap();
            args = vec![
                "validate",
                "--engine",
                "cpu",
                "--cases",
                &case.base,
                "--references",
                "refs",
                "--report",
                "report",
                "--junit",
                "junit.xml",
            ];
            "refs/thresholds.toml"
        }
        other => panic!("{}: unknown command {other}", case.name),
    };
    let file = dir.join(case.file.as_deref().unwrap_or(default_file));
    if !case.edit.is_empty() {
        let mut text = std::fs::read_to_string(&file).unwrap();
        for (from, to) in &case.edit {
            assert!(
                text.contains(from.as_str()),
                "{}: `{from}` not in {}",
                case.name,
                file.display()
            );
            text = text.replacen(from.as_str(), to, 1);
        }
        std::fs::write(&file, text).unwrap();
    }
    if let Some(n) = case.truncate_bytes {
        let bytes = std::fs::read(&file).unwrap();
        std::fs::write(&file, &bytes[..bytes.len() - n]).unwrap();
    }
    for (name, text) in &case.write {
        std::fs::write(dir.join(name), text).unwrap();
    }
    for name in &case.remove {
        std::fs::remove_file(dir.join(name)).unwrap();
    }
    match &case.args {
        Some(given) => command.args(given),
        None => command.args(&args),
    };
    command.args(&case.extra_args);
    command
}

fn listing(dir: &Path) -> Vec<PathBuf> {
    let mut all = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        for entry in std::fs::read_dir(&d).unwrap() {
            let path = entry.unwrap().path();
            if path.is_dir() {
                stack.push(path.clone());
            }
            all.push(path);
        }
    }
    all.sort();
    all
}

#[test]
fn every_malformed_input_is_refused_with_exit_2_one_message_and_no_output() {
    let text = std::fs::read_to_string(common::repo().join("tests/corpus/cases.toml")).unwrap();
    let corpus: Corpus = toml::from_str(&text).unwrap();
    assert!(corpus.case.len() >= 70, "{} cases", corpus.case.len());
    let mut outcomes = String::from("| case | exit | message |\n|---|---:|---|\n");
    let mut failures = Vec::new();
    for case in &corpus.case {
        let dir = tempfile::tempdir().unwrap();
        let mut command = prepare(case, dir.path());
        let before = listing(dir.path());
        let output = command.output().unwrap();
        let stderr = String::from_utf8_lossy(&output.stderr).trim().to_string();
        let code = output.status.code();
        outcomes += &format!(
            "| {} | {} | {} |\n",
            case.name,
            code.map_or("signal".into(), |c| c.to_string()),
            stderr.replace('|', "\\|").replace('\n', " ⏎ ")
        );
        let mut problems = Vec::new();
        if code != Some(2) {
            problems.push(format!("exit {code:?}"));
        }
        if stderr.contains("panicked") {
            problems.push("panicked".into());
        }
        if stderr.lines().count() != 1 {
            problems.push(format!("{} lines", stderr.lines().count()));
        }
        for expected in case.expect.iter().map(String::as_str).chain(["fix:"]) {
            if !stderr.contains(expected) {
                problems.push(format!("no `{expected}`"));
            }
        }
        for unwanted in &case.absent {
            if stderr.contains(unwanted.as_str()) {
                problems.push(format!("holds `{unwanted}`"));
            }
        }
        let after = listing(dir.path());
        let written: Vec<_> = after.iter().filter(|p| !before.contains(p)).collect();
        if !written.is_empty() {
            problems.push(format!("wrote {written:?}"));
        }
        if !problems.is_empty() {
            failures.push(format!(
                "{}: {}\n    {stderr}",
                case.name,
                problems.join(", ")
            ));
        }
    }
    let target = common::repo().join("target");
    std::fs::create_dir_all(&target).unwrap();
    std::fs::write(target.join("corpus-outcomes.md"), &outcomes).unwrap();
    assert!(
        failures.is_empty(),
        "{} of {} cases:\n{}",
        failures.len(),
        corpus.case.len(),
        failures.join("\n")
    );
}
