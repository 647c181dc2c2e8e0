//! The validation report: `summary.json`, PNG plots and `index.html` in the
//! report folder, plus the three engines' data under `data/`, so that
//! `talus report DIR` re-renders it without running anything.
//!
//! This file writes and re-reads the folder and renders `index.html`;
//! `tables` gives the results as tables, `figures` draws the plots (with
//! `plots`).

mod figures;
pub mod junit;
pub mod plots;
mod tables;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::output;
use crate::record::{RunRecord, Snapshot};
use crate::refcodes::reference;
use crate::scenario::{LoadOptions, Scenario};
use crate::spheres;
use crate::validate::curves;
use crate::validate::history::History;
use crate::validate::sensitivity::Sensitivity;
use crate::validate::thresholds::Thresholds;
use crate::validate::{CaseRuns, Summary};
use figures::{case_plots, ensemble_plots, trend_plots};
pub use tables::table_text;
use tables::{html, sensitivity_html, table_html};

/// An ensemble case's curves as mean and band, beside each engine's folder
/// under `data/<case>/`.
const BANDS_FILE: &str = "bands.csv";

/// A `talus sensitivity` run's table, in the folder of its unperturbed run.
const SENSITIVITY_FILE: &str = "sensitivity.json";

/// Writes data, plots, `summary.json` and `index.html` into `dir`.
/// `sensitivity`: the table of a `talus sensitivity` run whose unperturbed
/// run this is (saved as sensitivity.json, shown on the page; without one a
/// previous run's is removed).
pub fn write(
    dir: &Path,
    summary: &Summary,
    runs: &[CaseRuns],
    history: Option<&History>,
    sensitivity: Option<&Sensitivity>,
) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    // index.html is written last: until then a previous report's page must
    // not stand beside this report's half-written files.
    let index = dir.join("index.html");
    if let Err(e) = std::fs::remove_file(&index) {
        if e.kind() != std::io::ErrorKind::NotFound {
            return Err(Error::io(&index, e));
        }
    }
    for run in runs {
        for (engine, record) in &run.records {
            let data = dir.join("data").join(&run.case).join(engine);
            std::fs::create_dir_all(&data).map_err(|e| Error::io(&data, e))?;
            output::write_series(&data.join("series.csv"), &record.samples)?;
            crate::io::write_atomically(&data.join("final.csv"), |w| {
                spheres::write_csv(w, &record.final_state.spheres)
            })?;
            if !record.trajectories.is_empty() {
                output::write_trajectories(&data.join("trajectories.csv"), &record.trajectories)?;
            }
        }
        if !run.bands.is_empty() {
            curves::write(
                &dir.join("data").join(&run.case).join(BANDS_FILE),
                &run.bands,
            )?;
        }
    }
    let sensitivity_file = dir.join(SENSITIVITY_FILE);
    match sensitivity {
        Some(table) => {
            let json = serde_json::to_string_pretty(table).expect("the table serialises");
            crate::io::write_atomically(&sensitivity_file, |w| {
                std::io::Write::write_all(w, json.as_bytes())
            })?;
        }
        None => {
            if let Err(e) = std::fs::remove_file(&sensitivity_file) {
                if e.kind() != std::io::ErrorKind::NotFound {
                    return Err(Error::io(&sensitivity_file, e));
                }
            }
        }
    }
    let json = serde_json::to_string_pretty(summary).expect("the summary serialises");
    crate::io::write_atomically(&dir.join("summary.json"), |w| {
        std::io::Write::write_all(w, json.as_bytes())
    })?;
    render(dir, summary, runs, history)
}

/// Re-reads a report folder written by `write` (the scenarios and
/// thresholds from where the run found them) and renders it again.
pub fn rerender(dir: &Path, history: Option<&History>) -> Result<Summary> {
    let summary: Summary = read_json(
        &dir.join("summary.json"),
        "restore the file, or run `talus validate --report` again",
    )?;
    let mut runs = Vec::new();
    // The contact suite's cases are built in code: its figures are in the
    // summary itself.
    let stored_cases = match summary.suite {
        Some(crate::validate::Suite::Contact) => &[][..],
        _ => &summary.cases[..],
    };
    for case in stored_cases {
        let path = PathBuf::from(&case.scenario);
        let scenario = Scenario::load(&path, LoadOptions::default())?;
        let thresholds_file = path
            .parent()
            .and_then(Path::parent)
            .unwrap_or(Path::new("."))
            .join("thresholds.toml");
        let thresholds = Thresholds::load(&thresholds_file)?;
        let rules = thresholds.cases.get(&case.case).cloned().ok_or_else(|| {
            Error::Input(crate::error::InputError::new(
                &thresholds_file,
                crate::error::Location::File,
                format!("no thresholds for case `{}`", case.case),
                format!("add a [cases.{}] table", case.case),
            ))
        })?;
        let mut records = Vec::new();
        let engines = [summary.engine.as_str(), "liggghts", "yade"];
        for engine in engines {
            let data = dir.join("data").join(&case.case).join(engine);
            let trajectories = data.join("trajectories.csv");
            let samples = reference::read_series(&data.join("series.csv"))?;
            let final_spheres =
                reference::read_spheres_with_ids(&data.join("final.csv"), scenario.spheres.len())?;
            records.push((
                engine.to_string(),
                RunRecord {
                    engine: engine.to_string(),
                    device: String::new(),
                    final_state: Snapshot {
                        step: scenario.run.steps,
                        t_s: scenario.duration_s(),
                        spheres: final_spheres,
                    },
                    samples,
                    snapshots: Vec::new(),
                    trajectories: if trajectories.exists() {
                        reference::read_trajectories(&trajectories)?
                    } else {
                        Vec::new()
                    },
                    steps: scenario.run.steps,
                    wall_time_s: 0.0,
                },
            ));
        }
        let bands_file = dir.join("data").join(&case.case).join(BANDS_FILE);
        let bands = if bands_file.exists() {
            curves::read(&bands_file)?
        } else {
            Vec::new()
        };
        runs.push(CaseRuns {
            case: case.case.clone(),
            scenario,
            thresholds: rules,
            records,
            bands,
        });
    }
    render(dir, &summary, &runs, history)?;
    Ok(summary)
}

fn render(
    dir: &Path,
    summary: &Summary,
    runs: &[CaseRuns],
    history: Option<&History>,
) -> Result<()> {
    let mut sections = String::new();
    let sensitivity_file = dir.join(SENSITIVITY_FILE);
    if sensitivity_file.exists() {
        let table: Sensitivity = read_json(
            &sensitivity_file,
            "run `talus sensitivity --out DIR` again, or remove the file",
        )?;
        sections.push_str(&sensitivity_html(&table));
    }
    if !summary.figures.is_empty() {
        let _ = writeln!(sections, "<h2 id=\"contact\">Contact suite: talus under both tangential laws against the paper</h2>");
        for (k, figure) in summary.figures.iter().enumerate() {
            let file = format!("contact-{k}.svg");
            plots::line_plot(
                &dir.join(&file),
                &plots::LinePlot {
                    title: &figure.title,
                    x_label: &figure.x_label,
                    y_label: &figure.y_label,
                    log_y: false,
                    curves: figure
                        .series
                        .iter()
                        .map(|(name, points)| plots::Curve::line(name.clone(), points.clone()))
                        .collect(),
                    band: None,
                    markers: false,
                },
            )?;
            let _ = writeln!(
                sections,
                "<figure><img src=\"{file}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>",
                c = html(&figure.title)
            );
        }
    }
    for run in runs {
        let mut images = case_plots(dir, run)?;
        images.extend(ensemble_plots(dir, summary, &run.case)?);
        let _ = writeln!(sections, "<h2 id=\"{0}\">{0}</h2>", html(&run.case));
        for (file, caption) in images {
            let _ = writeln!(
                sections,
                "<figure><img src=\"{file}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>",
                c = html(&caption)
            );
        }
    }
    if let Some(h) = history.filter(|h| !h.rows.is_empty()) {
        let _ = writeln!(
            sections,
            "<h2 id=\"history\">History ({} runs)</h2>",
            h.rows.len()
        );
        for (file, caption) in trend_plots(dir, summary, h)? {
            let _ = writeln!(
                sections,
                "<figure><img src=\"{file}\" alt=\"{c}\"><figcaption>{c}</figcaption></figure>",
                c = html(&caption)
            );
        }
    }
    let page = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>talus validate: {verdict}</title>\n<style>\n\
         body {{ font-family: sans-serif; margin: 2em; }} table {{ border-collapse: collapse; }}\n\
         td, th {{ border: 1px solid #999; padding: 0.2em 0.6em; text-align: right; }} td:first-child, td:nth-child(2) {{ text-align: left; }}\n\
         .pass {{ background: #d8f5d0; }} .fail {{ background: #f8c8c8; }} figure {{ display: inline-block; margin: 0.5em; max-width: 100%; }}\n\
         img {{ width: 900px; max-width: 100%; height: auto; }} .verdicts {{ font-size: 1.15em; }} .wide {{ overflow-x: auto; }}\n\
         </style></head><body>\n<h1>talus validate: {verdict}</h1>\n\
         <p>{date}, commit {commit}, engine {engine} on {device}; machine {machine}; {n} metrics in {t:.1} s.</p>\n{verdicts}\n<div class=\"wide\">{table}</div>\n{sections}</body></html>\n",
        verdict = if summary.passed() { "PASS" } else { "FAIL" },
        date = html(&summary.date),
        commit = html(&summary.commit),
        machine = html(if summary.machine.is_empty() { "not recorded" } else { &summary.machine }),
        verdicts = tables::verdicts_html(summary),
        engine = html(&summary.engine),
        device = html(&summary.device),
        n = summary.results.len(),
        t = summary.wall_time_s,
        table = table_html(summary),
    );
    crate::io::write_atomically(&dir.join("index.html"), |w| {
        std::io::Write::write_all(w, page.as_bytes())
    })
}

/// A JSON file of the report folder; a malformed one is an input error at
/// its line, with `fix`.
fn read_json<T: serde::de::DeserializeOwned>(file: &Path, fix: &str) -> Result<T> {
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    serde_json::from_str(&text).map_err(|e| {
        Error::Input(crate::error::InputError::line(
            file,
            e.line() as u64,
            e.to_string(),
            fix,
        ))
    })
}
