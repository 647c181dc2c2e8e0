//! `talus case new` and `talus thresholds suggest`: a case of one's own
//! (README "Adding a case"). A case is a folder NAME/ with scenario.toml
//! under the references folder; its name is the folder's. Its thresholds
//! table is `[cases.NAME]` in that folder's thresholds.toml.

use std::path::{Component, Path, PathBuf};

use anyhow::{bail, Context, Result};

use talus::scenario::names;
use talus::validate::suggest;

use super::load;

/// The references folder: `--references DIR`, else `$TALUS_REFERENCES`,
/// else ./reference/ (every command looks it up in this order).
pub(crate) fn references_dir(given: Option<&Path>) -> PathBuf {
    given
        .map(Path::to_path_buf)
        .or_else(|| std::env::var_os("TALUS_REFERENCES").map(PathBuf::from))
        .unwrap_or_else(|| PathBuf::from("reference"))
}

/// The case folders (with a scenario.toml) under `dir`, sorted.
pub(crate) fn known_cases(dir: &Path) -> Vec<String> {
    let mut cases: Vec<String> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| e.path().join("scenario.toml").is_file())
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .collect();
    cases.sort();
    cases
}

const THRESHOLDS_HEAD: &str = "# Regression thresholds of `talus validate` for the cases in this folder\n# (the format: the header of talus's reference/thresholds.toml and the\n# README, \"Adding a case\"). `talus thresholds suggest CASE --write` appends\n# a case's table.\nfalse_alarm_rate = 0.01\n[cases]\n";

/// `talus case new NAME --scenario FILE`: DIR/NAME/scenario.toml (and the
/// scenario's sphere file), and DIR/thresholds.toml when DIR has none.
pub(crate) fn case_new(name: &str, scenario_file: &Path, references: Option<&Path>) -> Result<()> {
    if let Some(problem) = names::name_problem(name) {
        bail!("case name `{name}` {problem} (fix: {})", names::NAME_FIX);
    }
    // The scenario must load as it is before anything is written.
    let scenario = load(scenario_file, false)?;
    let dir = references_dir(references);
    let case_dir = dir.join(name);
    if case_dir.exists() {
        bail!(
            "{}: the case already exists (fix: choose another name, or remove the folder; cases there: {})",
            case_dir.display(),
            known_cases(&dir).join(", ")
        );
    }
    let text = std::fs::read_to_string(scenario_file)
        .with_context(|| format!("cannot read {}", scenario_file.display()))?;
    let table: toml::Table = toml::from_str(&text)
        .with_context(|| format!("cannot parse {}", scenario_file.display()))?;
    let sphere_file = table
        .get("particles")
        .and_then(|p| p.get("file"))
        .and_then(|f| f.as_str())
        .map(PathBuf::from);
    if let Some(file) = sphere_file.as_deref() {
        if file.is_relative() && file.components().any(|c| c == Component::ParentDir) {
            bail!(
                "{}: particles.file = {:?} points outside the scenario's folder; the case copies it beside its scenario.toml (fix: put the sphere file in the scenario's folder or below it)",
                scenario_file.display(),
                file.display()
            );
        }
    }
    // Everything goes into a temporary folder beside the case, renamed
    // into place at the end: no half-made case is left behind.
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot make {}", dir.display()))?;
    let staging = tempfile::Builder::new()
        .prefix(&format!(".{name}-"))
        .tempdir_in(&dir)
        .with_context(|| format!("cannot write in {}", dir.display()))?;
    std::fs::write(staging.path().join("scenario.toml"), &text)
        .with_context(|| format!("cannot write in {}", dir.display()))?;
    if let Some(file) = sphere_file.as_deref().filter(|f| f.is_relative()) {
        let from = scenario_file.parent().unwrap_or(Path::new(".")).join(file);
        let to = staging.path().join(file);
        if let Some(parent) = to.parent() {
            std::fs::create_dir_all(parent)?;
        }
        std::fs::copy(&from, &to).with_context(|| format!("cannot copy {}", from.display()))?;
    }
    let thresholds = dir.join("thresholds.toml");
    if !thresholds.exists() {
        talus::io::write_atomically(&thresholds, |w| {
            std::io::Write::write_all(w, THRESHOLDS_HEAD.as_bytes())
        })?;
    }
    let staged = staging.keep();
    std::fs::rename(&staged, &case_dir)
        .with_context(|| format!("cannot make {}", case_dir.display()))?;
    let here = if references.is_some() {
        format!(" --references {}", dir.display())
    } else {
        String::new()
    };
    println!(
        "talus case new: {} ({} spheres) in {}\nnext: talus reference {name}{here}   (LIGGGHTS and YADE; add --realizations 8 for a chaotic case)\nthen: talus thresholds suggest {name}{here} --write\nthen: talus validate{here} --cases {name}",
        scenario.name,
        scenario.spheres.len(),
        case_dir.display()
    );
    Ok(())
}

/// The case folder of `name` under the references folder, or an error that
/// lists the known cases and where they were looked for.
pub(crate) fn case_dir(name: &str, references: Option<&Path>) -> Result<PathBuf> {
    let dir = references_dir(references);
    let case_dir = dir.join(name);
    if !case_dir.join("scenario.toml").is_file() {
        let known = known_cases(&dir);
        bail!(
            "no case `{name}` in {} (cases there: {}) (fix: give one of them, --references DIR for another folder, or make it with `talus case new {name} --scenario FILE`)",
            dir.display(),
            if known.is_empty() { "none".to_string() } else { known.join(", ") }
        );
    }
    Ok(case_dir)
}

/// `talus thresholds suggest NAME [--write]`.
pub(crate) fn thresholds_suggest(name: &str, references: Option<&Path>, write: bool) -> Result<()> {
    let case_dir = case_dir(name, references)?;
    let table = suggest::suggest(name, &case_dir)?;
    if !write {
        print!("{table}");
        return Ok(());
    }
    let file = references_dir(references).join("thresholds.toml");
    let existing = std::fs::read_to_string(&file).unwrap_or_else(|_| THRESHOLDS_HEAD.to_string());
    let parsed: toml::Table =
        toml::from_str(&existing).with_context(|| format!("cannot parse {}", file.display()))?;
    if parsed.get("cases").and_then(|c| c.get(name)).is_some() {
        bail!(
            "{}: [cases.{name}] is already there (fix: edit it, or remove it and run this again)",
            file.display()
        );
    }
    let mut text = existing;
    if !text.ends_with('\n') {
        text.push('\n');
    }
    text.push('\n');
    text.push_str(&table);
    // The new file must still load as thresholds before it replaces the old.
    let check = tempfile::NamedTempFile::new_in(file.parent().unwrap_or(Path::new(".")))?;
    std::fs::write(check.path(), &text)?;
    talus::validate::thresholds::Thresholds::load(check.path())?;
    talus::io::write_atomically(&file, |w| std::io::Write::write_all(w, text.as_bytes()))?;
    print!("{table}");
    println!(
        "talus thresholds suggest: appended [cases.{name}] to {}",
        file.display()
    );
    Ok(())
}
