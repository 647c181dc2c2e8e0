//! Bad input: exit status 2, one message naming the file and the key or
//! line, no panic, and no output folder.

mod common;

use std::path::Path;
use std::process::Command;

struct Outcome {
    status: Option<i32>,
    stderr: String,
    out_dir_exists: bool,
}

fn talus_run(scenario: &Path, out: &Path) -> Outcome {
    let output = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--engine", "cpu", "--out"])
        .arg(out)
        .arg(scenario)
        .output()
        .unwrap();
    Outcome {
        status: output.status.code(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        out_dir_exists: out.exists(),
    }
}

/// Runs a variant of `case` and checks the refusal names `file` and `place`.
fn refused(case: &str, replacements: &[(&str, &str)], file: &str, place: &str) {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant(case, dir.path(), replacements);
    let out = dir.path().join("out");
    let o = talus_run(&scenario, &out);
    assert_eq!(o.status, Some(2), "stderr: {}", o.stderr);
    assert!(!o.stderr.contains("panicked"), "{}", o.stderr);
    assert_eq!(
        o.stderr.trim().lines().count(),
        1,
        "one message: {}",
        o.stderr
    );
    assert!(o.stderr.contains(file), "names {file}: {}", o.stderr);
    assert!(o.stderr.contains(place), "names {place}: {}", o.stderr);
    assert!(
        o.stderr.contains("fix:"),
        "says what would fix it: {}",
        o.stderr
    );
    assert!(!o.out_dir_exists, "no output folder for a refused scenario");
}

#[test]
fn unknown_key() {
    refused(
        "packing-poly",
        &[("friction = 0.5", "friction = 0.5\nfrction = 0.4")],
        "scenario.toml",
        ":17:",
    );
}

#[test]
fn negative_radius_in_a_distribution() {
    refused(
        "packing-poly",
        &[("min_m = 0.0016", "min_m = -0.0016")],
        "scenario.toml",
        "particles.distribution.min_m",
    );
}

#[test]
fn a_missing_sphere_file_is_named() {
    refused(
        "collision-pair",
        &[("file = \"spheres.csv\"", "file = \"bad.csv\"")],
        "bad.csv",
        "No such file",
    );
}

#[test]
fn negative_radius_in_a_sphere_file() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant("collision-pair", dir.path(), &[]);
    let csv = std::fs::read_to_string(dir.path().join("spheres.csv")).unwrap();
    std::fs::write(
        dir.path().join("spheres.csv"),
        csv.replace("0.015,0.0,0.0021,0.002", "0.015,0.0,0.0021,-0.002"),
    )
    .unwrap();
    let o = talus_run(&scenario, &dir.path().join("out"));
    assert_eq!(o.status, Some(2));
    assert!(
        o.stderr.contains("spheres.csv:6:") && o.stderr.contains("not positive"),
        "{}",
        o.stderr
    );
    assert!(!o.out_dir_exists);
}

#[test]
fn min_above_max() {
    refused(
        "packing-poly",
        &[(
            "min_m = 0.0016, max_m = 0.0024",
            "min_m = 0.0024, max_m = 0.0016",
        )],
        "scenario.toml",
        "particles.distribution.min_m",
    );
}

#[test]
fn spheres_that_cannot_fit() {
    refused(
        "packing-poly",
        &[("count = 2000", "count = 4000")],
        "scenario.toml",
        "particles.insertion",
    );
    // 44 % of the region: passes the quick volume check, jams during insertion.
    refused(
        "packing-poly",
        &[("count = 2000", "count = 3000")],
        "scenario.toml",
        "particles.insertion",
    );
}

#[test]
fn time_step_above_the_rayleigh_limit() {
    refused(
        "packing-poly",
        &[("dt_s = 2.0e-5", "dt_s = 2.0e-4")],
        "scenario.toml",
        "run.dt_s",
    );
}

#[test]
fn missing_sphere_file() {
    refused(
        "collision-pair",
        &[("file = \"spheres.csv\"", "file = \"nowhere.csv\"")],
        "nowhere.csv",
        "cannot read",
    );
}

#[test]
fn malformed_csv_row() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant("collision-pair", dir.path(), &[]);
    let csv = std::fs::read_to_string(dir.path().join("spheres.csv")).unwrap();
    for (bad, line) in [
        (
            csv.replace("1,0.00205,0.0,0.03,", "1,0.00205,zero,0.03,"),
            "spheres.csv:5:",
        ),
        (
            csv.replace("1,0.00205,0.0,0.03,0.002,-0.5,0.0,0.0", "1,0.00205,0.0"),
            "spheres.csv:5:",
        ),
    ] {
        std::fs::write(dir.path().join("spheres.csv"), bad).unwrap();
        let o = talus_run(&scenario, &dir.path().join("out"));
        assert_eq!(o.status, Some(2));
        assert!(o.stderr.contains(line), "{}", o.stderr);
        assert!(!o.out_dir_exists);
    }
}

#[test]
fn force_accepts_a_large_time_step_in_check() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant(
        "packing-poly",
        dir.path(),
        &[("dt_s = 2.0e-5", "dt_s = 2.0e-4")],
    );
    let run = |force: bool| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_talus"));
        c.arg("check").arg(&scenario);
        if force {
            c.arg("--force");
        }
        c.output().unwrap().status.code()
    };
    assert_eq!(run(false), Some(2));
    assert_eq!(run(true), Some(0));
}

/// A scenario whose tables exceed the memory available is refused before
/// anything is written, with the number of spheres that would fit.
#[test]
fn a_scenario_larger_than_memory_says_how_many_spheres_fit() {
    // The memory available said to be half what packing-small's 1000
    // spheres need (a scenario larger than this machine's memory would be
    // tens of millions of spheres to generate).
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant("packing-small", dir.path(), &[]);
    let needed = talus::engine::cpu::CpuEngine::memory_bytes(&common::load(&scenario));
    let out = dir.path().join("out");
    let output = Command::new(env!("CARGO_BIN_EXE_talus"))
        .args(["run", "--engine", "cpu", "--out"])
        .arg(&out)
        .arg(&scenario)
        .env("TALUS_CPU_MEMORY_AVAILABLE_BYTES", (needed / 2).to_string())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("fix:"), "{stderr}");
    assert!(!out.exists(), "nothing written");
    // About half of the 1000 fit (the grid's cells take their share first).
    let fit: u64 = stderr
        .split("about ")
        .last()
        .and_then(|rest| rest.split(" spheres fit").next())
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no count of spheres that fit: {stderr}"));
    assert!((300..=500).contains(&fit), "{fit} spheres fit: {stderr}");
}
