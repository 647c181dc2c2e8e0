//! Interrupted runs: `talus run` killed with SIGKILL at a random moment
//! leaves only files that are complete (each output is written to a
//! temporary name and renamed), and `talus run --resume DIR` continues from
//! the last checkpoint to the result of an uninterrupted run — bit-identical
//! on the CPU engine.

mod common;

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use rand_chacha::rand_core::{Rng, SeedableRng};
use talus::engine::checkpoint;

fn talus() -> Command {
    Command::new(env!("CARGO_BIN_EXE_talus"))
}

fn run_to_end(args: &[&str]) -> std::process::Output {
    let out = talus().args(args).output().unwrap();
    assert!(
        out.status.success(),
        "talus {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Runs `talus run` with a fault after its `n`th checkpoint
/// (`checkpoint::FAULT_VARIABLE`): `abort` ends it there as a kill would.
fn run_until_abort(args: &[&str], n: u64) {
    let o = talus()
        .args(args)
        .env(checkpoint::FAULT_VARIABLE, format!("{n},abort"))
        .output()
        .unwrap();
    assert!(
        !o.status.success(),
        "talus {args:?} ended before its checkpoint {n}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// When to kill a run.
#[derive(Debug, Clone, Copy)]
enum Kill {
    /// This long after the start.
    After(Duration),
}

/// Starts `talus run` writing to `out`, kills it with SIGKILL at `when`, and
/// returns whether it was still running then.
fn run_and_kill(args: &[&str], out: &Path, when: Kill) -> bool {
    let log = out.with_extension("log");
    let mut child = talus()
        .args(args)
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(&log).unwrap())
        .spawn()
        .unwrap();
    let started = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let stderr = std::fs::read_to_string(&log).unwrap_or_default();
            assert!(status.success(), "talus {args:?} failed: {stderr}");
            return false;
        }
        let due = match when {
            Kill::After(d) => started.elapsed() >= d,
        };
        if due {
            break;
        }
        std::thread::sleep(Duration::from_millis(2));
    }
    child.kill().unwrap(); // SIGKILL on Unix
    child.wait().unwrap();
    true
}

/// What a killed run may leave: complete files only, besides temporaries
/// named `.NAME.partial`.
fn assert_no_half_written_file(dir: &Path, n_spheres: usize, context: &str) {
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().into_owned();
        match name.as_str() {
            n if n.starts_with('.') && n.ends_with(".partial") => {}
            ".talus.lock" => {} // the folder's lock file (an empty marker)
            "initial.csv" | "final.csv" => {
                let spheres = talus::spheres::read_csv(&path)
                    .unwrap_or_else(|e| panic!("{context}: {name} unreadable: {e}"));
                assert_eq!(spheres.len(), n_spheres, "{context}: {name}");
            }
            "checkpoint.bin" => {
                checkpoint::read(dir).unwrap_or_else(|e| panic!("{context}: {e}"));
            }
            "series.csv" | "final.vtk" | "trajectories.csv" | "run.toml" => {
                // Written at the end, run.toml last: present means complete.
                assert!(
                    dir.join("run.toml").exists() || name != "run.toml",
                    "{context}"
                );
                let text = std::fs::read_to_string(&path).unwrap();
                assert!(text.ends_with('\n'), "{context}: {name} is cut short");
            }
            other => panic!("{context}: unexpected file {other}"),
        }
    }
}

fn assert_same_files(a: &Path, b: &Path, names: &[&str], context: &str) {
    for name in names {
        let (x, y) = (
            std::fs::read(a.join(name)).unwrap(),
            std::fs::read(b.join(name)).unwrap(),
        );
        assert!(
            x == y,
            "{context}: {name} differs from the uninterrupted run"
        );
    }
}

#[test]
fn killed_cpu_runs_resume_to_the_bit_identical_result() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::reference_scenario("packing-small");
    let scenario = scenario.to_str().unwrap();
    let whole = dir.path().join("whole");
    let started = Instant::now();
    run_to_end(&[
        "run",
        "--engine",
        "cpu",
        "--out",
        whole.to_str().unwrap(),
        scenario,
    ]);
    let duration = started.elapsed();
    assert!(
        !whole.join(checkpoint::FILE_NAME).exists(),
        "a finished run removes its checkpoint"
    );

    let seed = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap()
        .as_nanos() as u64;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut resumed = 0;
    for attempt in 0..3 {
        let uniform = rng.next_u32() as f64 / u32::MAX as f64;
        // A random moment inside the run (start-up included), or just
        // after a checkpoint chosen at random (the run aborts there: no
        // race with the machine's speed).
        let out = dir.path().join(format!("killed-{attempt}"));
        let out_s = out.to_str().unwrap();
        let args = [
            "run",
            "--engine",
            "cpu",
            "--checkpoint-every",
            "5",
            "--out",
            out_s,
            scenario,
        ];
        let (killed, context) = if attempt == 0 {
            let when = Kill::After(duration.mul_f64(0.05 + 0.9 * uniform));
            (
                run_and_kill(&args, &out, when),
                format!("seed {seed}, attempt {attempt}: killed at {when:?}"),
            )
        } else {
            // packing-small: 81 samples, a checkpoint every 5.
            let n = 1 + (uniform * 15.0) as u64;
            run_until_abort(&args, n);
            (
                true,
                format!("seed {seed}, attempt {attempt}: aborted after checkpoint {n}"),
            )
        };
        if !out.exists() {
            continue; // killed before the folder was made: nothing to check
        }
        assert_no_half_written_file(&out, 1000, &context);
        if killed && out.join(checkpoint::FILE_NAME).exists() {
            run_to_end(&["run", "--resume", out_s, "--threads", "1"]);
            assert_same_files(
                &whole,
                &out,
                &["series.csv", "final.csv", "final.vtk"],
                &context,
            );
            assert!(!out.join(checkpoint::FILE_NAME).exists(), "{context}");
            let leftovers: Vec<_> = std::fs::read_dir(&out)
                .unwrap()
                .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
                .filter(|n| n.ends_with(".partial"))
                .collect();
            assert!(leftovers.is_empty(), "{context}: {leftovers:?}");
            resumed += 1;
        }
    }
    assert!(resumed >= 2, "seed {seed}: the aborted attempts resumed");
}

#[test]
fn resume_refuses_a_finished_run_a_changed_scenario_and_a_cut_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::variant("collision-pair", dir.path(), &[]);
    let out = dir.path().join("out");
    let out_s = out.to_str().unwrap();
    let scenario_s = scenario.to_str().unwrap();
    run_to_end(&["run", "--engine", "cpu", "--out", out_s, scenario_s]);
    let refused = |what: &str, expected: &str| {
        let o = talus().args(["run", "--resume", out_s]).output().unwrap();
        let stderr = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(2), "{what}: {stderr}");
        assert!(stderr.contains(expected), "{what}: {stderr}");
        assert!(stderr.contains("fix:"), "{what}: {stderr}");
        assert!(!stderr.contains("panicked"), "{what}: {stderr}");
    };
    refused("finished", "nothing to resume");

    // A checkpoint of the first sample only: run with a huge K, kill early
    // is timing-dependent, so write one through the library instead.
    let loaded = common::load(&scenario);
    let mut engine = talus::engine::cpu::CpuEngine::new(&loaded).unwrap();
    let identity = checkpoint::RunIdentity {
        talus_version: env!("CARGO_PKG_VERSION").into(),
        scenario: std::fs::canonicalize(&scenario)
            .unwrap()
            .display()
            .to_string(),
        scenario_sha256: loaded.file_sha256.clone(),
        initial_csv_sha256: talus::io::sha256_hex(&talus::output::initial_csv_bytes(&loaded)),
        engine: "cpu".into(),
        grid: talus::scenario::GridKind::LinkedList,
        force_dt: false,
    };
    let progress = talus::engine::driver::Progress {
        walls_enabled: vec![true; loaded.walls.len()],
        ..Default::default()
    };
    let state = talus::engine::Engine::save_state(&mut engine).unwrap();
    checkpoint::write(&out, &identity, &progress, &state).unwrap();
    let text = std::fs::read_to_string(&scenario).unwrap();
    std::fs::write(&scenario, format!("{text}\n# edited\n")).unwrap();
    refused("scenario changed", "changed since the run");
    std::fs::write(&scenario, text).unwrap();
    let spheres = dir.path().join("spheres.csv");
    let csv = std::fs::read_to_string(&spheres).unwrap();
    std::fs::write(&spheres, csv.replace("0,-0.00205,", "0,-0.00206,")).unwrap();
    refused("sphere file changed", "its spheres changed since the run");
    std::fs::write(&spheres, &csv).unwrap();

    let path = out.join(checkpoint::FILE_NAME);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
    // A cut file no longer matches its SHA-256.
    refused("truncated", "damaged");
    std::fs::write(&path, b"not a checkpoint").unwrap();
    refused("garbage", "not a talus checkpoint");
    // The intact checkpoint resumes to the end.
    std::fs::write(&path, &bytes).unwrap();
    run_to_end(&["run", "--resume", out_s]);

    // A fresh run into a used folder first removes the old run's
    // checkpoint and run.toml, so neither stands beside its new files:
    // held after its first checkpoint (a fault that waits), the new run's
    // folder has its own checkpoint and no run.toml.
    checkpoint::write(&out, &identity, &progress, &state).unwrap();
    let old_checkpoint = std::fs::read(out.join(checkpoint::FILE_NAME)).unwrap();
    let mut fresh = talus()
        .args([
            "run",
            "--engine",
            "cpu",
            "--checkpoint-every",
            "1",
            "--out",
            out_s,
            scenario_s,
        ])
        .env(checkpoint::FAULT_VARIABLE, "1,hang")
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let started = Instant::now();
    while out.join("run.toml").exists()
        || std::fs::read(out.join(checkpoint::FILE_NAME)).ok().as_ref() == Some(&old_checkpoint)
        || !out.join(checkpoint::FILE_NAME).exists()
    {
        assert!(
            started.elapsed().as_secs() < 60,
            "the old run's files stayed, or no checkpoint of the new run came"
        );
        assert!(fresh.try_wait().unwrap().is_none(), "the held run ended");
        std::thread::sleep(Duration::from_millis(2));
    }
    // Meanwhile the folder is locked: a resume is refused, whatever the
    // machine's speed (the run waits at its fault).
    let second = talus().args(["run", "--resume", out_s]).output().unwrap();
    let stderr = String::from_utf8_lossy(&second.stderr);
    assert_eq!(second.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("being written by another talus"),
        "{stderr}"
    );
    // Killed there, it leaves a checkpoint that resumes to the end.
    fresh.kill().unwrap();
    fresh.wait().unwrap();
    run_to_end(&["run", "--resume", out_s]);
    assert!(out.join("run.toml").exists() && !out.join(checkpoint::FILE_NAME).exists());
}

#[test]
fn killed_gpu_run_resumes_to_the_same_result() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    // Three spheres: no contention in the GPU's atomics, so the GPU run is
    // reproducible and the resumed one must match it exactly.
    let scenario = common::variant(
        "collision-pair",
        dir.path(),
        &[("duration_s = 1.0e-3", "duration_s = 4.0e-3")],
    );
    let scenario_s = scenario.to_str().unwrap();
    let whole = dir.path().join("whole");
    run_to_end(&[
        "run",
        "--engine",
        "gpu",
        "--out",
        whole.to_str().unwrap(),
        scenario_s,
    ]);
    let out = dir.path().join("killed");
    let out_s = out.to_str().unwrap();
    // Aborted just after its second checkpoint (of 8000 steps, sampled
    // every step: one every 200 samples), however fast the GPU.
    run_until_abort(
        &[
            "run",
            "--engine",
            "gpu",
            "--checkpoint-every",
            "200",
            "--out",
            out_s,
            scenario_s,
        ],
        2,
    );
    assert!(out.join(checkpoint::FILE_NAME).exists());
    let n = common::load(&scenario).spheres.len();
    assert_no_half_written_file(&out, n, "gpu");
    run_to_end(&["run", "--resume", out_s]);
    assert_same_files(&whole, &out, &["series.csv", "final.csv"], "gpu");
}
