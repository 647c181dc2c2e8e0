//! References made elsewhere (a cluster): `talus export --np N` writes a
//! self-contained job folder (the code's input, a job script for `mpirun`
//! and one for Slurm, and a manifest of what it was made from), and
//! `talus reference CASE --import DIR` reads the dumps that job left,
//! checks they belong to the case's scenario and spheres, and stores them
//! as a reference with the job's provenance (code, version, ranks, host,
//! wall time).

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use super::{setup_sha256, ReferenceMeta};
use crate::error::{Error, InputError, Location, Result};
use crate::io::sha256_hex;
use crate::record::RunRecord;
use crate::refcodes::{liggghts, state, yade, Code};
use crate::scenario::Scenario;

/// The manifest `talus export` writes into a job folder.
pub const MANIFEST: &str = "talus-job.toml";
/// What the job script leaves beside the dumps.
const HOST_FILE: &str = "talus-host.txt";
const WALL_TIME_FILE: &str = "talus-wall-time-s.txt";
const STDOUT_FILE: &str = "talus-stdout.txt";
const VERSION_FILE: &str = "talus-version.txt";

/// What a job folder was made from, checked on import.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JobManifest {
    pub code: String,
    /// MPI ranks (LIGGGHTS) or threads (YADE).
    pub ranks: usize,
    pub scenario_name: String,
    pub realization: u32,
    /// The scenario file and initial spheres' hashes (as a stored
    /// reference's meta.toml): the case the job belongs to.
    pub setup_sha256: String,
    pub talus_version: String,
    /// The command the job script runs.
    pub command: String,
    /// SHA-256 of each input file written, so an edited input is refused.
    pub inputs_sha256: BTreeMap<String, String>,
}

/// The command a job runs, with `ranks` ranks (LIGGGHTS) or threads (YADE).
fn job_command(code: Code, ranks: usize) -> String {
    match code {
        Code::Liggghts if ranks > 1 => format!(
            "${{MPIRUN:-mpirun}} -np {ranks} liggghts -in {} -log log.liggghts",
            liggghts::SCRIPT
        ),
        Code::Liggghts => format!("liggghts -in {} -log log.liggghts", liggghts::SCRIPT),
        Code::Yade => format!(
            "TALUS_EXPORT_DIR=. HOME=\"$PWD/home\" yade -n -x -j{ranks} {}",
            yade::SCRIPT
        ),
    }
}

/// The job scripts and manifest of an export with `ranks` ranks, added to
/// the exported `inputs` (name, contents).
pub fn job_files(
    scenario: &Scenario,
    code: Code,
    ranks: usize,
    inputs: &[(String, Vec<u8>)],
) -> Vec<(String, Vec<u8>)> {
    let command = job_command(code, ranks);
    let version = match code {
        Code::Liggghts => "head -n 1 log.liggghts",
        Code::Yade => "HOME=\"$PWD/home\" yade --version 2>/dev/null | grep -i yade | head -n 1",
    };
    let job = format!(
        "#!/bin/sh\n\
         # Written by `talus export` for {name} (realization {realization}): runs {code} in\n\
         # this folder and leaves what `talus reference CASE --import DIR` reads.\n\
         # MPIRUN overrides the launcher (e.g. MPIRUN=srun under Slurm).\n\
         set -e\n\
         cd \"$(dirname \"$0\")\"\n\
         mkdir -p home\n\
         hostname > {HOST_FILE}\n\
         start=$(date +%s)\n\
         {command} > {STDOUT_FILE} 2>&1\n\
         echo $(( $(date +%s) - start )) > {WALL_TIME_FILE}\n\
         {version} > {VERSION_FILE} || true\n",
        name = scenario.name,
        realization = scenario.realization,
        code = code.name(),
    );
    let (tasks, cpus) = match code {
        Code::Liggghts => (ranks, 1),
        Code::Yade => (1, ranks),
    };
    let slurm = format!(
        "#!/bin/bash\n\
         # Slurm job for this folder (sbatch job.slurm); set the time limit and\n\
         # the partition your cluster needs.\n\
         #SBATCH --job-name=talus-{name}\n\
         #SBATCH --ntasks={tasks}\n\
         #SBATCH --cpus-per-task={cpus}\n\
         #SBATCH --time=24:00:00\n\
         #SBATCH --output=slurm-%j.out\n\
         cd \"$SLURM_SUBMIT_DIR\"\n\
         MPIRUN=srun exec sh ./job.sh\n",
        name = scenario.name,
    );
    let manifest = JobManifest {
        code: code.name().to_string(),
        ranks,
        scenario_name: scenario.name.clone(),
        realization: scenario.realization,
        setup_sha256: setup_sha256(scenario).2,
        talus_version: env!("CARGO_PKG_VERSION").to_string(),
        command,
        inputs_sha256: inputs
            .iter()
            .map(|(name, bytes)| (name.clone(), sha256_hex(bytes)))
            .collect(),
    };
    let manifest = format!(
        "# What this job folder was made from; `talus reference CASE --import`\n# checks it. Do not edit.\n{}",
        toml::to_string(&manifest).expect("the manifest serialises")
    );
    vec![
        ("job.sh".to_string(), job.into_bytes()),
        ("job.slurm".to_string(), slurm.into_bytes()),
        (MANIFEST.to_string(), manifest.into_bytes()),
    ]
}

fn refused(file: &Path, message: String, fix: &str) -> Error {
    Error::Input(InputError::new(file, Location::File, message, fix))
}

/// Reads a job folder's manifest.
pub fn read_manifest(dir: &Path) -> Result<JobManifest> {
    let file = dir.join(MANIFEST);
    let text = std::fs::read_to_string(&file).map_err(|e| Error::io(&file, e))?;
    toml::from_str(&text).map_err(|e| {
        Error::Input(crate::error::toml_error(
            &file,
            &text,
            &e,
            "export the job folder again with `talus export SCENARIO --to CODE --np N --out DIR`",
        ))
    })
}

/// The run a job folder holds, for `scenario` (the case's scenario at the
/// manifest's realization): its record and provenance.
pub fn import(scenario: &Scenario, dir: &Path) -> Result<(Code, RunRecord, ReferenceMeta)> {
    let manifest = read_manifest(dir)?;
    let file = dir.join(MANIFEST);
    let code = match manifest.code.as_str() {
        "liggghts" => Code::Liggghts,
        "yade" => Code::Yade,
        other => {
            return Err(refused(
                &file,
                format!("code `{other}` is neither liggghts nor yade"),
                "export the job folder again",
            ))
        }
    };
    let setup = setup_sha256(scenario).2;
    if manifest.setup_sha256 != setup {
        return Err(refused(
            &file,
            format!(
                "the job was made from another scenario file or other spheres than {} realization {} (setup {} here, {} in the job)",
                scenario.path.display(),
                scenario.realization,
                &setup[..12],
                &manifest.setup_sha256.get(..12).unwrap_or("?")
            ),
            "import it into the case it was exported from, or export this case again and rerun the job",
        ));
    }
    for (name, expected) in &manifest.inputs_sha256 {
        let input = dir.join(name);
        let bytes = std::fs::read(&input).map_err(|e| Error::io(&input, e))?;
        if &sha256_hex(&bytes) != expected {
            return Err(refused(
                &input,
                "differs from the file `talus export` wrote (edited after the export)".into(),
                "export the job folder again and rerun the job unedited",
            ));
        }
    }
    let read = |name: &str| -> Result<String> {
        let f = dir.join(name);
        std::fs::read_to_string(&f).map_err(|e| {
            if e.kind() == std::io::ErrorKind::NotFound {
                refused(
                    &f,
                    "is missing: the job has not run to its end here (not started, still running, or failed: its output is in talus-stdout.txt)".into(),
                    "run job.sh (or sbatch job.slurm) in the folder, and import once it has finished",
                )
            } else {
                Error::io(&f, e)
            }
        })
    };
    let wall_time_s: f64 = read(WALL_TIME_FILE)?.trim().parse().map_err(|_| {
        refused(
            &dir.join(WALL_TIME_FILE),
            "holds no number of seconds".into(),
            "rerun job.sh",
        )
    })?;
    let host = read(HOST_FILE)?.trim().to_string();
    let stdout = read(STDOUT_FILE)?;
    let version_line = read(VERSION_FILE).unwrap_or_default();
    let (dump_file, dumps, version, loop_time_s) = match code {
        Code::Liggghts => {
            let log = read("log.liggghts")?;
            let f = dir.join(liggghts::DUMP);
            let dumps = liggghts::parse_dump(&f, &read(liggghts::DUMP)?, scenario)?;
            let version = log
                .lines()
                .find(|l| l.starts_with("LIGGGHTS (Version"))
                .unwrap_or(version_line.trim())
                .trim()
                .to_string();
            (f, dumps, version, super::liggghts_loop_time_s(&log))
        }
        Code::Yade => {
            if !stdout.lines().any(|l| l.trim() == "talus-done") {
                return Err(refused(
                    &dir.join(STDOUT_FILE),
                    "YADE did not finish the run (no `talus-done` line)".into(),
                    "look at the end of that file, fix the cause and rerun job.sh",
                ));
            }
            let f = dir.join(yade::STATES);
            let dumps = yade::parse_states(&f, &read(yade::STATES)?, scenario)?;
            let loop_time = stdout
                .lines()
                .find_map(|l| l.strip_prefix("talus-loop-time ")?.trim().parse().ok());
            (f, dumps, version_line.trim().to_string(), loop_time)
        }
    };
    let ranks = manifest.ranks;
    let device = match code {
        Code::Liggghts => format!("{ranks} MPI rank(s) on {host}"),
        Code::Yade => format!("{ranks} thread(s) on {host}"),
    };
    let record = state::record_from_states(
        scenario,
        dumps,
        &dump_file,
        code.name(),
        &device,
        wall_time_s,
    )?;
    let finished = std::fs::metadata(dir.join(WALL_TIME_FILE))
        .and_then(|m| m.modified())
        .unwrap_or_else(|_| std::time::SystemTime::now());
    let meta = ReferenceMeta {
        host: Some(host),
        ranks: Some(ranks),
        imported_from: Some(
            std::fs::canonicalize(dir)
                .unwrap_or_else(|_| dir.to_path_buf())
                .display()
                .to_string(),
        ),
        ..ReferenceMeta::of_run(
            scenario,
            code,
            version,
            manifest.command.replace("${MPIRUN:-mpirun}", "mpirun"),
            finished,
            wall_time_s,
            loop_time_s,
        )
    };
    Ok((code, record, meta))
}
