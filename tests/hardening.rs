//! Hostile and careless use that the malformed-input corpus cannot express
//! (issue 21): signals, damaged checkpoints, folders reused by runs, the
//! one time rule of check, run and export, where the references are looked
//! up, and the hints of a numerically unsafe stop.

mod common;

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use talus::engine::checkpoint;

fn talus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_talus"))
}

fn output(command: &mut Command) -> (Option<i32>, String, String) {
    let Output {
        status,
        stdout,
        stderr,
    } = command.output().unwrap();
    (
        status.code(),
        String::from_utf8_lossy(&stdout).into_owned(),
        String::from_utf8_lossy(&stderr).into_owned(),
    )
}

/// `talus run --engine cpu [extra] --out OUT SCENARIO`, to the end.
fn run_cpu(out: &Path, scenario: &Path, extra: &[&str]) -> (Option<i32>, String, String) {
    output(
        talus()
            .args(["run", "--engine", "cpu"])
            .args(extra)
            .arg("--out")
            .arg(out)
            .arg(scenario),
    )
}

/// packing-small for 0.3 s: 15 000 steps sampled every 500, long enough to
/// be interrupted after its first checkpoint on any machine.
fn short_pour(dir: &Path) -> std::path::PathBuf {
    common::variant(
        "packing-small",
        dir,
        &[("duration_s = 0.8", "duration_s = 0.3")],
    )
}

/// Starts a CPU run with a checkpoint at every sample, sends it SIGINT once
/// its first checkpoint exists, and returns its exit status and stderr.
fn interrupt_after_first_checkpoint(scenario: &Path, out: &Path) -> (Option<i32>, String) {
    let log = out.with_extension("log");
    let mut child = talus()
        .args(["run", "--engine", "cpu", "--checkpoint-every", "1", "--out"])
        .arg(out)
        .arg(scenario)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while !out.join(checkpoint::FILE_NAME).exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "the run ended before its first checkpoint"
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "no checkpoint after 120 s"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap()
        .success());
    let status = child.wait().unwrap();
    (status.code(), std::fs::read_to_string(&log).unwrap())
}

#[test]
fn ctrl_c_writes_a_checkpoint_says_how_to_resume_and_the_resume_is_bit_identical() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = short_pour(dir.path());
    let interrupted = dir.path().join("interrupted");
    let (code, stderr) = interrupt_after_first_checkpoint(&scenario, &interrupted);
    assert_eq!(code, Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted")
            && stderr.contains(&format!("--resume {}", interrupted.display())),
        "{stderr}"
    );
    assert!(interrupted.join(checkpoint::FILE_NAME).exists());
    assert!(
        !interrupted.join("run.toml").exists(),
        "an interrupted run is not complete"
    );
    let (code, _, stderr) = output(talus().args(["run", "--resume"]).arg(&interrupted));
    assert_eq!(code, Some(0), "{stderr}");
    let whole = dir.path().join("whole");
    let (code, _, stderr) = run_cpu(&whole, &scenario, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    for file in ["final.csv", "series.csv"] {
        assert_eq!(
            std::fs::read(interrupted.join(file)).unwrap(),
            std::fs::read(whole.join(file)).unwrap(),
            "{file} of the interrupted and resumed run"
        );
    }
}

#[test]
fn a_checkpoint_with_one_flipped_byte_is_refused_and_kept() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = short_pour(dir.path());
    let out = dir.path().join("run");
    let (code, stderr) = interrupt_after_first_checkpoint(&scenario, &out);
    assert_eq!(code, Some(130), "{stderr}");
    let file = out.join(checkpoint::FILE_NAME);
    let good = std::fs::read(&file).unwrap();
    // The header's JSON, a blob's middle, the last byte: each is caught.
    for at in [60, good.len() / 2, good.len() - 1] {
        let mut bad = good.clone();
        bad[at] ^= 0x01;
        std::fs::write(&file, &bad).unwrap();
        let (code, _, stderr) = output(talus().args(["run", "--resume"]).arg(&out));
        assert_eq!(code, Some(2), "byte {at}: {stderr}");
        assert!(
            stderr.contains("checkpoint.bin")
                && stderr.contains("damaged")
                && stderr.contains("fix:"),
            "byte {at}: {stderr}"
        );
        assert_eq!(
            std::fs::read(&file).unwrap(),
            bad,
            "byte {at}: the refused checkpoint changed"
        );
    }
}

#[test]
fn a_fresh_run_removes_the_outputs_of_the_previous_run_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    let with_extras = common::variant(
        "collision-pair",
        dir.path(),
        &[(
            "trajectory_ids = [0, 1, 2]",
            "trajectory_ids = [0, 1, 2]\nsnapshot_times_s = [5.0e-4]",
        )],
    );
    let out = dir.path().join("out");
    let (code, _, stderr) = run_cpu(&out, &with_extras, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(out.join("snapshots/t_0.000500s.csv").exists());
    assert!(out.join("trajectories.csv").exists());
    std::fs::write(out.join("notes.txt"), "mine\n").unwrap();
    std::fs::write(out.join("snapshots/keep.txt"), "mine too\n").unwrap();
    let plain = dir.path().join("plain.toml");
    let text = std::fs::read_to_string(&with_extras).unwrap();
    std::fs::write(
        &plain,
        text.replace(
            "trajectory_ids = [0, 1, 2]\nsnapshot_times_s = [5.0e-4]",
            "",
        ),
    )
    .unwrap();
    let (code, _, stderr) = run_cpu(&out, &plain, &[]);
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        !out.join("snapshots/t_0.000500s.csv").exists(),
        "a stale snapshot is left"
    );
    assert!(
        !out.join("snapshots/t_0.000500s.vtk").exists(),
        "a stale snapshot is left"
    );
    assert!(
        !out.join("trajectories.csv").exists(),
        "stale trajectories are left"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("notes.txt")).unwrap(),
        "mine\n"
    );
    assert_eq!(
        std::fs::read_to_string(out.join("snapshots/keep.txt")).unwrap(),
        "mine too\n"
    );
    let meta = std::fs::read_to_string(out.join("run.toml")).unwrap();
    assert!(
        meta.contains("outputs = [") && meta.contains("\"final.vtk\""),
        "{meta}"
    );
}

#[test]
fn a_run_stopped_by_too_few_contact_slots_leaves_no_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant(
        "packing-small",
        dir.path(),
        &[(
            "dt_s = 2.0e-5",
            "dt_s = 2.0e-5\nmax_contacts_per_particle = 1",
        )],
    );
    let out = dir.path().join("out");
    let (code, _, stderr) = run_cpu(&out, &scenario, &["--checkpoint-every", "1"]);
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("history slots") && stderr.contains("fix:"),
        "{stderr}"
    );
    assert!(
        !out.join(checkpoint::FILE_NAME).exists(),
        "a resume would replay the same overflow"
    );
}

#[test]
fn an_automatic_time_step_divides_the_sample_interval_for_check_run_and_export() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant(
        "packing-small",
        dir.path(),
        &[
            ("dt_s = 2.0e-5", "dt_s = \"auto\""),
            ("sample_interval_s = 0.01", "sample_interval_s = 0.005"),
        ],
    );
    let (code, stdout, stderr) = output(talus().arg("check").arg(&scenario));
    assert_eq!(code, Some(0), "{stderr}");
    assert!(
        stdout.contains("lowered to divide the sample interval into"),
        "{stdout}"
    );
    let loaded = common::load(&scenario);
    let every = loaded.output.sample_every_steps;
    assert!((every as f64 * loaded.run.dt_s - 0.005).abs() < 1e-12 * 0.005);
    assert!(loaded.run.dt_s <= loaded.run.dt_auto_limit_s.unwrap());
    assert_eq!(
        loaded.run.steps,
        160 * every,
        "0.8 s is 160 sample intervals"
    );
    for to in ["liggghts", "yade"] {
        let (code, _, stderr) = output(
            talus()
                .args(["export"])
                .arg(&scenario)
                .args(["--to", to, "--out"])
                .arg(dir.path().join(to)),
        );
        assert_eq!(code, Some(0), "{to}: {stderr}");
    }
}

#[test]
fn validate_looks_for_references_in_the_options_the_environment_and_the_current_folder_only() {
    let elsewhere = tempfile::tempdir().unwrap();
    let (code, _, stderr) = output(
        talus()
            .current_dir(elsewhere.path())
            .env_remove("TALUS_REFERENCES")
            .args(["validate", "--engine", "cpu", "--cases", "collision-pair"]),
    );
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("--references, then $TALUS_REFERENCES, then ./reference/")
            && stderr.contains("fix:"),
        "{stderr}"
    );
    let (code, stdout, stderr) = output(
        talus()
            .current_dir(elsewhere.path())
            .env("TALUS_REFERENCES", common::repo().join("reference"))
            .args([
                "validate",
                "--engine",
                "cpu",
                "--cases",
                "collision-pair",
                "--json",
            ]),
    );
    assert_eq!(code, Some(0), "{stderr}");
    let summary: serde_json::Value = serde_json::from_str(&stdout).unwrap();
    let used = summary["references"].as_str().unwrap();
    assert!(
        used.ends_with("reference (from TALUS_REFERENCES)"),
        "{used}"
    );
}

#[test]
fn a_stop_under_absurd_gravity_blames_gravity_not_the_sphere_file() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant(
        "collision-pair",
        dir.path(),
        &[(
            "gravity_m_s2 = [0.0, 0.0, 0.0]",
            "gravity_m_s2 = [0.0, 0.0, -1.0e7]",
        )],
    );
    let (code, _, stderr) = run_cpu(&dir.path().join("out"), &scenario, &[]);
    assert_eq!(code, Some(3), "{stderr}");
    assert!(
        stderr.contains("gravity") && !stderr.contains("sphere file"),
        "{stderr}"
    );
}

#[test]
fn sigterm_during_talus_reference_stops_the_code_and_removes_its_temporary_folder() {
    if std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
        .all(|dir| !dir.join("liggghts").is_file())
    {
        assert!(
            std::env::var_os("TALUS_REQUIRE_GPU").is_none(),
            "liggghts is required (scripts/test installs it)"
        );
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let case = dir.path().join("case");
    std::fs::create_dir(&case).unwrap();
    common::variant("packing-small", &case, &[]);
    let temporary = dir.path().join("tmp");
    std::fs::create_dir(&temporary).unwrap();
    let mut child = talus()
        .env("TMPDIR", &temporary)
        .args(["reference", "--code", "liggghts"])
        .arg(&case)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    // Once LIGGGHTS has written its first dump, it is running.
    let running = || {
        std::fs::read_dir(&temporary)
            .unwrap()
            .flatten()
            .any(|e| e.path().join("dump.state").exists())
    };
    while !running() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "talus reference ended before LIGGGHTS ran"
        );
        assert!(
            started.elapsed() < Duration::from_secs(120),
            "LIGGGHTS did not start"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    let pid = child.id().to_string();
    assert!(Command::new("kill")
        .args(["-TERM", &pid])
        .status()
        .unwrap()
        .success());
    let out = child.wait_with_output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(130), "{stderr}");
    assert!(
        stderr.contains("interrupted") && stderr.contains("fix:"),
        "{stderr}"
    );
    // (Open MPI, which LIGGGHTS is built with, keeps a session folder of
    // its own there: only talus's are counted.)
    let left: Vec<_> = std::fs::read_dir(&temporary)
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("talus-"))
        })
        .collect();
    assert!(left.is_empty(), "left behind: {left:?}");
    assert!(
        !case.join("liggghts").exists(),
        "an interrupted reference was stored"
    );
}
