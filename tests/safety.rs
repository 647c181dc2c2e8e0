//! Numerical safety: a run that blows up (non-finite state, a speed above
//! the bound, an overlap above half a radius) stops within one sample with
//! exit status 3 and one message naming the sphere, the time and the likely
//! cause; the series up to the stop is written and run.toml says "stopped".

mod common;

use std::path::Path;
use std::process::Command;

struct Stopped {
    message: String,
    series_rows: usize,
    run_toml: String,
}

fn stopped_run(scenario: &Path, out: &Path, extra: &[&str]) -> Stopped {
    stopped_run_on("cpu", scenario, out, extra)
}

fn stopped_run_on(engine: &str, scenario: &Path, out: &Path, extra: &[&str]) -> Stopped {
    let o = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--engine", engine, "--out"])
        .arg(out)
        .args(extra)
        .arg(scenario)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    assert_eq!(o.status.code(), Some(3), "stderr: {stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
    let lines: Vec<&str> = stderr.lines().filter(|l| l.starts_with("error")).collect();
    assert_eq!(lines.len(), 1, "one message: {stderr}");
    let mut series = csv::Reader::from_path(out.join("series.csv")).unwrap();
    // Every row must parse: the partial series stays readable.
    let rows: Vec<csv::StringRecord> = series.records().map(|r| r.unwrap()).collect();
    let series_rows = rows.len();
    Stopped {
        message: lines[0].to_string(),
        series_rows,
        run_toml: std::fs::read_to_string(out.join("run.toml")).unwrap(),
    }
}

#[test]
fn a_forced_large_time_step_stops_with_exit_3_naming_sphere_time_and_cause() {
    let dir = tempfile::tempdir().unwrap();
    // 50× the pour's time step: the spheres pass half their radius per step.
    let scenario = common::variant(
        "packing-small",
        dir.path(),
        &[("dt_s = 2.0e-5", "dt_s = 1.0e-3")],
    );
    let out = dir.path().join("out");
    let s = stopped_run(&scenario, &out, &["--force", "--checkpoint-every", "1"]);
    assert!(s.message.contains("sphere "), "{}", s.message);
    assert!(s.message.contains("t = "), "{}", s.message);
    assert!(s.message.contains("time step too large"), "{}", s.message);
    assert!(s.series_rows >= 1);
    assert!(
        s.run_toml.contains("status = \"stopped\""),
        "{}",
        s.run_toml
    );
    assert!(s.run_toml.contains("stop_reason"), "{}", s.run_toml);
    // A resume would replay the same stop: the checkpoint is gone, and a
    // resume says the run has ended.
    assert!(!out.join("checkpoint.bin").exists());
    let o = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--resume"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("stopped as numerically unsafe"), "{stderr}");
}

/// collision-pair with spheres 0 and 1 moved to `x0` and `x1` (m).
fn pair_at(dir: &Path, x0: f64, x1: f64, extra_run: &str) -> std::path::PathBuf {
    let scenario = common::variant(
        "collision-pair",
        dir,
        &[
            (
                "file = \"spheres.csv\"",
                "file = \"spheres.csv\"\nmax_initial_overlap = 10.0",
            ),
            (
                "duration_s = 1.0e-3",
                &format!("duration_s = 1.0e-4\n{extra_run}"),
            ),
        ],
    );
    let csv = std::fs::read_to_string(dir.join("spheres.csv")).unwrap();
    let csv = csv
        .replace("0,-0.00205,0.0,0.03", &format!("0,{x0},0.0,0.03"))
        .replace("1,0.00205,0.0,0.03", &format!("1,{x1},0.0,0.03"));
    std::fs::write(dir.join("spheres.csv"), csv).unwrap();
    scenario
}

#[test]
fn spheres_overlapping_beyond_the_limit_at_the_start_stop_at_t_0() {
    let dir = tempfile::tempdir().unwrap();
    // r = 2 mm, centres 2.4 mm apart: δ = 1.6 mm = 0.8 r.
    let scenario = pair_at(dir.path(), -0.0012, 0.0012, "");
    let s = stopped_run(&scenario, &dir.path().join("out"), &[]);
    assert!(s.message.contains("sphere 0"), "{}", s.message);
    assert!(s.message.contains("overlaps sphere 1"), "{}", s.message);
    assert!(s.message.contains("t = 0"), "{}", s.message);
    assert!(s.message.contains("overlap at the start"), "{}", s.message);
    assert!(s.message.contains("fix the sphere file"), "{}", s.message);
    assert_eq!(s.series_rows, 1, "stopped at the first sample");
}

#[test]
fn a_non_finite_state_stops_the_run() {
    let dir = tempfile::tempdir().unwrap();
    // Concentric spheres have no contact normal: the force is NaN.
    let scenario = pair_at(dir.path(), 0.0, 0.0, "max_overlap_per_radius = 100.0");
    let s = stopped_run(&scenario, &dir.path().join("out"), &[]);
    assert!(s.message.contains("not finite"), "{}", s.message);
    assert!(s.message.contains("concentric"), "{}", s.message);
    assert!(
        s.message.contains("sphere 0") || s.message.contains("sphere 1"),
        "{}",
        s.message
    );
    assert_eq!(s.series_rows, 2, "stopped at the first sample after step 0");
}

#[test]
fn a_non_finite_state_stops_the_gpu_run_too() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let scenario = pair_at(dir.path(), 0.0, 0.0, "max_overlap_per_radius = 100.0");
    let s = stopped_run_on("gpu", &scenario, &dir.path().join("out"), &[]);
    assert!(s.message.contains("not finite"), "{}", s.message);
    // f32 arithmetic may take a step longer to turn the state non-finite.
    assert!(s.series_rows <= 3, "{} samples", s.series_rows);
}

/// packing-small held to 0.5 m/s: its spheres pass that speed while they
/// fall, so `engine`'s run must stop on the speed bound.
fn stopped_above_half_a_metre_per_second(engine: &str) -> Stopped {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant(
        "packing-small",
        dir.path(),
        &[("dt_s = 2.0e-5", "dt_s = 2.0e-5\nmax_speed_m_s = 0.5")],
    );
    let s = stopped_run_on(engine, &scenario, &dir.path().join("out"), &[]);
    assert!(
        s.message.contains("above the bound 5.0000e-1 m/s"),
        "{}",
        s.message
    );
    s
}

#[test]
fn a_speed_above_the_bound_stops_the_run() {
    let s = stopped_above_half_a_metre_per_second("cpu");
    assert!(s.run_toml.contains("status = \"stopped\""));
}

/// The GPU finds its fastest sphere in the sample's reduce (not by reading
/// every sphere back): that value alone must be enough to stop the run.
#[test]
fn a_speed_above_the_bound_stops_the_gpu_run_too() {
    if common::gpu().is_none() {
        return;
    }
    stopped_above_half_a_metre_per_second("gpu");
}
