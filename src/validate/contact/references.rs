//! The reference codes' runs of the contact suite: every impact the suite
//! needs, exported and run in the real LIGGGHTS and YADE by `talus
//! reference --suite contact`, measured as talus's runs are
//! (`Impact::outcome`) and stored, one row per impact, in
//! reference/contact/<code>.csv with the run's provenance in
//! reference/contact/<code>.toml. `validate --suite contact` reads them
//! back (`Runner::Stored`), so each row of the suite carries both codes'
//! values beside talus's.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::impact::{Impact, Outcome};
use crate::error::{Error, InputError, Location, Result};
use crate::physics::Vec3;
use crate::refcodes::{self, reference, Code};

/// The folder of the stored runs, beside contact.toml.
pub const FOLDER: &str = "contact";

/// One stored impact: its key (`Impact::key`), whether the code can
/// express it (else `note` says why not), and what it measured.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct Row {
    impact: String,
    expressed: bool,
    contact_time_s: f64,
    max_overlap_m: f64,
    max_force_n: f64,
    vx_m_s: f64,
    vy_m_s: f64,
    vz_m_s: f64,
    wx_rad_s: f64,
    wy_rad_s: f64,
    wz_rad_s: f64,
    note: String,
}

impl Row {
    fn new(impact: String, outcome: &Outcome, note: String) -> Row {
        let (v, w) = (outcome.velocity_m_s, outcome.spin_rad_s);
        Row {
            impact,
            expressed: outcome.contact_time_s.is_finite(),
            contact_time_s: outcome.contact_time_s,
            max_overlap_m: outcome.max_overlap_m,
            max_force_n: outcome.max_force_n,
            vx_m_s: v.x,
            vy_m_s: v.y,
            vz_m_s: v.z,
            wx_rad_s: w.x,
            wy_rad_s: w.y,
            wz_rad_s: w.z,
            note,
        }
    }

    fn outcome(&self) -> Outcome {
        if !self.expressed {
            return Outcome::not_run();
        }
        Outcome {
            contact_time_s: self.contact_time_s,
            max_overlap_m: self.max_overlap_m,
            max_force_n: self.max_force_n,
            velocity_m_s: Vec3::new(self.vx_m_s, self.vy_m_s, self.vz_m_s),
            spin_rad_s: Vec3::new(self.wx_rad_s, self.wy_rad_s, self.wz_rad_s),
        }
    }
}

/// Where and how the stored runs were made.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    pub code: String,
    pub version: String,
    /// The command each impact's export was run with.
    pub command: String,
    /// UTC, RFC 3339.
    pub date: String,
    pub talus_commit: String,
    pub impacts: usize,
    /// Impacts the code's export refuses (the CSV's `note` says why).
    pub not_expressed: usize,
    pub wall_time_s: f64,
}

/// One code's stored outcomes, by impact key.
pub struct Outcomes {
    file: PathBuf,
    by_impact: BTreeMap<String, Outcome>,
    pub provenance: Provenance,
}

fn csv_file(dir: &Path, code: Code) -> PathBuf {
    dir.join(FOLDER).join(format!("{}.csv", code.name()))
}

fn meta_file(dir: &Path, code: Code) -> PathBuf {
    dir.join(FOLDER).join(format!("{}.toml", code.name()))
}

impl Outcomes {
    /// The stored runs of `code` in `dir` (the folder of contact.toml), or
    /// None where there are none.
    pub fn load(dir: &Path, code: Code) -> Result<Option<Outcomes>> {
        let file = csv_file(dir, code);
        if !file.is_file() {
            return Ok(None);
        }
        let meta = meta_file(dir, code);
        let text = std::fs::read_to_string(&meta).map_err(|e| Error::io(&meta, e))?;
        let provenance: Provenance = toml::from_str(&text).map_err(|e| {
            crate::error::toml_error(
                &meta,
                &text,
                &e,
                "it is written by `talus reference --suite contact`: run it again",
            )
        })?;
        let mut reader = csv::Reader::from_path(&file).map_err(|e| csv_error(&file, e))?;
        let mut by_impact = BTreeMap::new();
        for row in reader.deserialize::<Row>() {
            let row = row.map_err(|e| csv_error(&file, e))?;
            by_impact.insert(row.impact.clone(), row.outcome());
        }
        Ok(Some(Outcomes {
            file,
            by_impact,
            provenance,
        }))
    }

    /// The stored outcome of `impact` (NaN where the code cannot express
    /// it); an impact the file lacks is a stale reference.
    pub fn get(&self, code: Code, impact: &Impact) -> Result<Outcome> {
        let key = impact.key();
        self.by_impact.get(&key).copied().ok_or_else(|| {
            Error::Input(InputError::new(
                &self.file,
                Location::File,
                format!(
                    "has no {} run of the impact `{key}`, which the contact suite runs",
                    code.name()
                ),
                "the suite changed since the file was made: run `talus reference --suite contact`",
            ))
        })
    }
}

fn csv_error(file: &Path, e: csv::Error) -> Error {
    let location = e
        .position()
        .map_or(Location::File, |p| Location::Line(p.line()));
    Error::Input(InputError::new(
        file,
        location,
        e.to_string(),
        "it is written by `talus reference --suite contact`: run it again",
    ))
}

/// Runs every impact in `code` (`jobs` at a time), then replaces the
/// stored runs, the CSV and its provenance each written whole. An impact
/// the code's export refuses is stored as not expressed, with the
/// refusal; a run that fails stops everything and nothing is replaced.
pub fn run_and_store(
    dir: &Path,
    code: Code,
    impacts: &[Impact],
    jobs: usize,
    progress: &(dyn Fn(usize, usize) + Sync),
) -> Result<Provenance> {
    reference::locate(code)?;
    let started = std::time::Instant::now();
    let next = std::sync::atomic::AtomicUsize::new(0);
    let done = std::sync::atomic::AtomicUsize::new(0);
    let results: std::sync::Mutex<Vec<Option<Result<Ran>>>> =
        std::sync::Mutex::new((0..impacts.len()).map(|_| None).collect());
    std::thread::scope(|scope| {
        for _ in 0..jobs.clamp(1, impacts.len().max(1)) {
            scope.spawn(|| loop {
                let i = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                let Some(impact) = impacts.get(i) else {
                    return;
                };
                let result = run_one(code, impact);
                let failed = result.is_err();
                results.lock().expect("not poisoned")[i] = Some(result);
                progress(
                    done.fetch_add(1, std::sync::atomic::Ordering::SeqCst) + 1,
                    impacts.len(),
                );
                if failed {
                    // The others stop at their next impact.
                    next.store(impacts.len(), std::sync::atomic::Ordering::SeqCst);
                    return;
                }
            });
        }
    });
    let mut rows = Vec::new();
    let mut meta = None;
    for result in results
        .into_inner()
        .expect("not poisoned")
        .into_iter()
        .flatten()
    {
        let (row, m) = result?;
        meta = meta.or(m);
        rows.push(row);
    }
    let folder = dir.join(FOLDER);
    std::fs::create_dir_all(&folder).map_err(|e| Error::io(&folder, e))?;
    let meta = meta.ok_or_else(|| Error::Tool {
        program: code.binary().to_string(),
        message: "expressed none of the contact suite's impacts".to_string(),
        fix: "see each impact's note in the export's refusal".to_string(),
    })?;
    let provenance = Provenance {
        code: code.name().to_string(),
        version: meta.version,
        command: meta.command,
        date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        talus_commit: super::super::run::git_commit(dir),
        impacts: rows.len(),
        not_expressed: rows.iter().filter(|r| !r.expressed).count(),
        wall_time_s: started.elapsed().as_secs_f64(),
    };
    let file = csv_file(dir, code);
    crate::io::write_atomically(&file, |w| {
        let mut writer = csv::Writer::from_writer(w);
        for row in &rows {
            writer.serialize(row)?;
        }
        writer.flush()
    })?;
    let meta_path = meta_file(dir, code);
    let text = toml::to_string(&provenance).expect("plain fields serialize");
    crate::io::write_atomically(&meta_path, |w| {
        std::io::Write::write_all(w, text.as_bytes())
    })?;
    Ok(provenance)
}

/// What `code` measures of `impact`, run now (None: its export refuses
/// it), as `talus reference --suite contact` would store it.
pub fn run_now(code: Code, impact: &Impact) -> Result<Option<Outcome>> {
    let (row, _) = run_one(code, impact)?;
    Ok(row.expressed.then(|| row.outcome()))
}

/// One impact's stored row, and the run's provenance where the code ran it.
type Ran = (Row, Option<reference::ReferenceMeta>);

/// One impact in `code`.
fn run_one(code: Code, impact: &Impact) -> Result<Ran> {
    let dir = tempfile::tempdir().map_err(|e| Error::io(std::env::temp_dir().as_path(), e))?;
    let scenario = impact.scenario_in(dir.path())?;
    let exported = match code {
        Code::Liggghts => refcodes::liggghts::files(&scenario).map(|_| ()),
        Code::Yade => refcodes::yade::files(&scenario).map(|_| ()),
    };
    if let Err(refused) = exported {
        // Without the temporary folder, so the stored note is the same
        // in every run: "scenario.toml: key ...".
        let folder = format!("{}{}", dir.path().display(), std::path::MAIN_SEPARATOR);
        let refused = refused.to_string().replace(&folder, "");
        let note = format!("the {} export refuses it: {refused}", code.name());
        return Ok((Row::new(impact.key(), &Outcome::not_run(), note), None));
    }
    let (record, meta) = reference::run_code(&scenario, code, 1, &|_| {})?;
    let outcome = impact.outcome(&scenario, &record)?;
    Ok((Row::new(impact.key(), &outcome, String::new()), Some(meta)))
}
