//! References made elsewhere: `talus export --np 2` writes a job folder,
//! its job.sh runs LIGGGHTS under `mpirun -np 2` (here, as a cluster
//! would), `talus reference --import` stores the run with its provenance,
//! and the case validates; an edited input or another case's job is
//! refused.

mod common;

use std::path::Path;
use std::process::Command;

use common::{output_text as text, talus_in as talus};

fn ok(dir: &Path, args: &[&str]) -> String {
    let o = talus(dir, args);
    assert!(o.status.success(), "talus {}: {}", args.join(" "), text(&o));
    text(&o)
}

/// Runs a job folder's job.sh as a cluster's node would (OpenMPI refuses
/// root unless told: this machine's tests run as root).
fn run_job(job: &Path) {
    let o = Command::new("sh")
        .arg(job.join("job.sh"))
        .env("OMPI_ALLOW_RUN_AS_ROOT", "1")
        .env("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1")
        .output()
        .unwrap();
    let stdout = std::fs::read_to_string(job.join("talus-stdout.txt")).unwrap_or_default();
    assert!(o.status.success(), "job.sh: {}\n{stdout}", text(&o));
}

/// `talus reference CASE --references refs --import job`.
fn import_args(case: &str) -> [&str; 6] {
    ["reference", case, "--references", "refs", "--import", "job"]
}

#[test]
fn an_mpirun_job_made_by_export_imports_back_and_validates() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let scenario = common::repo().join("examples/unequal-impacts/scenario.toml");
    ok(
        d,
        &[
            "case",
            "new",
            "impacts",
            "--scenario",
            scenario.to_str().unwrap(),
            "--references",
            "refs",
        ],
    );
    let out = ok(
        d,
        &[
            "export",
            "refs/impacts/scenario.toml",
            "--to",
            "liggghts",
            "--np",
            "2",
            "--out",
            "job",
        ],
    );
    assert!(out.contains("sbatch job.slurm"), "{out}");
    let job = d.join("job");
    let script = std::fs::read_to_string(job.join("job.sh")).unwrap();
    assert!(script.contains("-np 2 liggghts -in in.talus"), "{script}");
    let slurm = std::fs::read_to_string(job.join("job.slurm")).unwrap();
    assert!(slurm.contains("#SBATCH --ntasks=2"), "{slurm}");
    let input = std::fs::read_to_string(job.join("in.talus")).unwrap();
    assert!(input.contains("processors * * 1"), "{input}");

    // Not run yet: refused, saying what to do.
    let o = talus(d, &import_args("impacts"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(text(&o).contains("run job.sh"), "{}", text(&o));

    run_job(&job);
    let out = ok(d, &import_args("impacts"));
    assert!(out.contains("2 MPI rank(s) on "), "{out}");
    let meta = std::fs::read_to_string(d.join("refs/impacts/liggghts/meta.toml")).unwrap();
    for key in [
        "ranks = 2",
        "host = ",
        "imported_from = ",
        "LIGGGHTS (Version",
        "mpirun -np 2",
    ] {
        assert!(meta.contains(key), "{key} in {meta}");
    }
    ok(
        d,
        &[
            "reference",
            "impacts",
            "--references",
            "refs",
            "--code",
            "yade",
        ],
    );
    ok(
        d,
        &[
            "thresholds",
            "suggest",
            "impacts",
            "--references",
            "refs",
            "--write",
        ],
    );
    let out = ok(
        d,
        &[
            "validate",
            "--references",
            "refs",
            "--cases",
            "impacts",
            "--engine",
            "cpu",
        ],
    );
    assert!(out.contains("PASS"), "{out}");

    // An input edited after the export is refused, naming the file.
    let mut edited = input.clone();
    edited.push_str("# edited\n");
    std::fs::write(job.join("in.talus"), edited).unwrap();
    let o = talus(d, &import_args("impacts"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("in.talus") && text(&o).contains("edited"),
        "{}",
        text(&o)
    );
    std::fs::write(job.join("in.talus"), &input).unwrap();

    // Another case's job (other spheres) is refused.
    let other = common::repo().join("reference/collision-pair/scenario.toml");
    ok(
        d,
        &[
            "case",
            "new",
            "pair",
            "--scenario",
            other.to_str().unwrap(),
            "--references",
            "refs",
        ],
    );
    let o = talus(d, &import_args("pair"));
    assert_eq!(o.status.code(), Some(2), "{}", text(&o));
    assert!(
        text(&o).contains("another scenario file or other spheres"),
        "{}",
        text(&o)
    );
}
