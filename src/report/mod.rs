//! The validation report: `summary.json`, PNG plots and `index.html` in the
//! report folder, plus the three engines' data under `data/`, so that
//! `talus report DIR` re-renders it without running anything.

pub mod junit;
pub mod plots;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};
use crate::metrics::bed::SamplingBox;
use crate::metrics::contacts::Contacts;
use crate::metrics::{bed, discharge, energy, impact};
use crate::output;
use crate::physics::sphere::Sphere;
use crate::physics::walls::{Hole, WallGeometry};
use crate::record::{RunRecord, Snapshot};
use crate::refcodes::reference;
use crate::scenario::{sphere_mass_kg, LoadOptions, Scenario};
use crate::spheres;
use crate::validate::case_metrics::{final_walls, Metric};
use crate::validate::curves::{self, CurveKind};
use crate::validate::history::History;
use crate::validate::sensitivity::{self, Sensitivity};
use crate::validate::thresholds::Thresholds;
use crate::validate::{CaseRuns, Summary, Verdict};
use plots::{Curve, LinePlot};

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
    for case in &summary.cases {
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
         .pass {{ background: #d8f5d0; }} .fail {{ background: #f8c8c8; }} figure {{ display: inline-block; margin: 0.5em; }} img {{ width: 640px; }}\n\
         </style></head><body>\n<h1>talus validate: {verdict}</h1>\n\
         <p>{date}, commit {commit}, engine {engine} on {device}; {n} metrics in {t:.1} s.</p>\n{table}\n{sections}</body></html>\n",
        verdict = if summary.passed() { "PASS" } else { "FAIL" },
        date = html(&summary.date),
        commit = html(&summary.commit),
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

/// The sensitivity table as an HTML section (bold: validate fails).
fn sensitivity_html(s: &Sensitivity) -> String {
    let t = sensitivity::table(s);
    let mut out = String::new();
    let _ = writeln!(
        out,
        "<h2 id=\"sensitivity\">Sensitivity</h2>\n<p>{}</p>\n<table>",
        html(&t.caption)
    );
    let header: String = t
        .header
        .iter()
        .map(|h| format!("<th>{}</th>", html(h)))
        .collect();
    let _ = writeln!(out, "<tr>{header}</tr>");
    for row in &t.rows {
        let cells: String = row
            .iter()
            .map(|(text, failed)| {
                if *failed {
                    format!("<td class=\"fail\"><b>{}</b></td>", html(text))
                } else {
                    format!("<td>{}</td>", html(text))
                }
            })
            .collect();
        let _ = writeln!(out, "<tr>{cells}</tr>");
    }
    let _ = writeln!(out, "</table>\n<ul>");
    for v in &t.verdicts {
        let _ = writeln!(out, "<li>{}</li>", html(v));
    }
    let _ = writeln!(out, "</ul>\n<p>{}</p>", html(&t.closing));
    out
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

fn html(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

fn number(v: Option<f64>) -> String {
    v.map_or("n/a".to_string(), |v| format!("{v:.5e}"))
}

/// A value, with ± its standard error and the realization count for an
/// ensemble's mean.
fn value_cell(
    v: Option<f64>,
    summary: Option<&crate::validate::statistics::Summary>,
    log: bool,
) -> String {
    match (v, summary) {
        (Some(v), Some(s)) if !log => format!("{v:.5e} ± {:.1e} (n {})", s.se(), s.n),
        (Some(v), Some(s)) => format!("{v:.5e} (ln ± {:.2}, n {})", s.se(), s.n),
        (v, _) => number(v),
    }
}

/// The test column: the tolerance of a deterministic metric; s against its
/// critical value for an ensemble's.
fn test_cell(r: &crate::validate::MetricResult) -> String {
    match &r.ensemble {
        Some(e) => format!(
            "s = {:.2} vs {:.2} ({})",
            e.binding.statistic, e.binding.critical, e.binding.reference
        ),
        None => r
            .tolerance
            .map_or("n/a".to_string(), |t| format!("{t:.2e}")),
    }
}

fn is_log(r: &crate::validate::MetricResult) -> bool {
    r.ensemble.as_ref().is_some_and(|e| e.log_scale)
}

fn table_html(summary: &Summary) -> String {
    let mut t = String::from(
        "<table>\n<tr><th>case</th><th>metric</th><th>unit</th><th>talus</th><th>YADE</th><th>LIGGGHTS</th>\
         <th>spread</th><th>tolerance, or s vs critical</th><th>theory</th><th>verdict</th><th>note</th></tr>\n",
    );
    for r in &summary.results {
        let class = if r.verdict == Verdict::Pass {
            "pass"
        } else {
            "fail"
        };
        let _ = writeln!(
            t,
            "<tr class=\"{class}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            html(&r.case),
            html(&r.metric),
            html(&r.unit),
            html(&value_cell(r.talus, r.ensemble.as_ref().map(|e| &e.talus), is_log(r))),
            html(&value_cell(r.yade, r.ensemble.as_ref().map(|e| &e.yade), is_log(r))),
            html(&value_cell(r.liggghts, r.ensemble.as_ref().map(|e| &e.liggghts), is_log(r))),
            number(r.spread),
            html(&test_cell(r)),
            r.theory.map_or(String::new(), |(a, b)| format!("[{a:.4e}, {b:.4e}]")),
            class,
            html(&r.note)
        );
    }
    t.push_str("</table>\n");
    t
}

/// The plain-text table printed by `talus validate`.
pub fn table_text(summary: &Summary) -> String {
    let mut t = format!(
        "{:<24} {:<34} {:>13} {:>13} {:>13} {:>11} {:>26}  verdict\n",
        "case", "metric", "talus", "YADE", "LIGGGHTS", "spread", "tolerance | s vs critical"
    );
    for r in &summary.results {
        let short = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.5e}"));
        let tiny = |v: Option<f64>| v.map_or("n/a".to_string(), |v| format!("{v:.2e}"));
        let _ = writeln!(
            t,
            "{:<24} {:<34} {:>13} {:>13} {:>13} {:>11} {:>26}  {}{}",
            r.case,
            r.metric,
            short(r.talus),
            short(r.yade),
            short(r.liggghts),
            tiny(r.spread),
            test_cell(r),
            if r.verdict == Verdict::Pass {
                "pass"
            } else {
                "FAIL"
            },
            if r.note.is_empty() {
                String::new()
            } else {
                format!(" ({})", r.note)
            }
        );
    }
    t
}

/// Per ensemble metric of `case`: each realization's value, per code, as
/// a strip (talus at x = 1, LIGGGHTS at 2, YADE at 3), with each code's mean
/// as a line across its strip.
fn ensemble_plots(dir: &Path, summary: &Summary, case: &str) -> Result<Vec<(String, String)>> {
    let mut images = Vec::new();
    for r in summary.results.iter().filter(|r| r.case == case) {
        let (Some(values), Some(test)) = (&r.realizations, &r.ensemble) else {
            continue;
        };
        let strip = |x: f64, v: &[f64]| -> Vec<(f64, f64)> {
            let n = v.len().max(1) as f64;
            v.iter()
                .enumerate()
                .map(|(k, &y)| (x - 0.2 + 0.4 * (k as f64 + 0.5) / n, y))
                .collect()
        };
        let mean_line = |x: f64, v: &[f64]| -> Vec<(f64, f64)> {
            let m = v.iter().sum::<f64>() / v.len().max(1) as f64;
            vec![(x - 0.3, m), (x + 0.3, m)]
        };
        let talus = summary.engine.clone();
        let mut curves = Vec::new();
        for (x, name, v) in [
            (1.0, talus.as_str(), &values.talus),
            (2.0, "liggghts", &values.liggghts),
            (3.0, "yade", &values.yade),
        ] {
            curves.push(Curve::line(
                format!("{name} ({} runs)", v.len()),
                strip(x, v),
            ));
            curves.push(Curve::line(format!("{name} mean"), mean_line(x, v)));
        }
        let file = format!("{case}-{}-realizations.png", r.metric);
        let title = format!(
            "{case}: {} per realization — {} (s = {:.2}, critical {:.2})",
            r.metric,
            if r.verdict == Verdict::Pass {
                "pass"
            } else {
                "FAIL"
            },
            test.binding.statistic,
            test.binding.critical
        );
        plots::strip_plot(
            &dir.join(&file),
            &plots::StripPlot {
                title: &title,
                y_label: &format!("{} [{}]", r.metric, r.unit),
                log_y: test.log_scale,
                curves,
                labels: [talus.as_str(), "LIGGGHTS", "YADE"],
            },
        )?;
        images.push((
            file,
            format!(
                "{case}: {} in each realization of talus, LIGGGHTS and YADE, with the means",
                r.metric
            ),
        ));
    }
    Ok(images)
}

fn spheres_of(record: &RunRecord) -> Vec<Sphere> {
    record.final_state.spheres.iter().map(|(_, s)| *s).collect()
}

/// The plots of one case: (file name, caption).
fn case_plots(dir: &Path, run: &CaseRuns) -> Result<Vec<(String, String)>> {
    let case = &run.case;
    let mut images = Vec::new();
    let mut emit =
        |name: &str, caption: String, draw: &dyn Fn(&Path) -> Result<()>| -> Result<()> {
            let file = format!("{case}_{name}.png");
            draw(&dir.join(&file))?;
            images.push((file, caption));
            Ok(())
        };
    let curves = |f: &dyn Fn(&RunRecord) -> Vec<(f64, f64)>| -> Vec<Curve> {
        run.records
            .iter()
            .map(|(name, r)| Curve::line(name.clone(), f(r)))
            .collect()
    };
    // An engine with an ensemble is drawn as its mean and band, not as its
    // first realization.
    let banded = |kind: CurveKind, single: Vec<Curve>| -> Vec<Curve> {
        single
            .into_iter()
            .map(|c| {
                match run
                    .bands
                    .iter()
                    .find(|b| b.kind == kind && b.engine == c.name)
                {
                    Some(b) => Curve {
                        name: format!("{} mean ± σ of {} runs", b.engine, b.realizations),
                        points: b.points.iter().map(|p| (p.x, p.mean)).collect(),
                        spread: b.points.iter().map(|p| (p.x, p.lo, p.hi)).collect(),
                    },
                    None => c,
                }
            })
            .collect()
    };
    emit(
        "kinetic_energy",
        format!("{case}: kinetic energy against time, every engine"),
        &|p| {
            plots::line_plot(
                p,
                &LinePlot {
                    title: &format!("{case}: kinetic energy"),
                    x_label: "t (s)",
                    y_label: "kinetic energy (J)",
                    log_y: true,
                    curves: banded(
                        CurveKind::KineticEnergy,
                        curves(&|r| {
                            r.samples
                                .iter()
                                .map(|s| (s.t_s, s.kinetic_energy_j()))
                                .collect()
                        }),
                    ),
                    band: None,
                    markers: false,
                },
            )
        },
    )?;
    let metrics: Vec<Metric> = run.thresholds.metrics.iter().map(|(m, _)| *m).collect();
    if metrics.contains(&Metric::EnergyDrift) {
        emit(
            "energy_drift",
            format!("{case}: relative total-energy drift against time"),
            &|p| {
                plots::line_plot(
                    p,
                    &LinePlot {
                        title: &format!("{case}: (E(t) − E(0)) / E(0)"),
                        x_label: "t (s)",
                        y_label: "relative energy drift",
                        log_y: false,
                        curves: curves(&|r| energy::relative_drift_series(&r.samples)),
                        band: None,
                        markers: false,
                    },
                )
            },
        )?;
    }
    if let Some((min_m, max_m)) = run.thresholds.sampling_box {
        let sampling = SamplingBox { min_m, max_m };
        let walls = final_walls(&run.scenario);
        let beds: Vec<(String, bed::BedStatistics, Vec<f64>)> = run
            .records
            .iter()
            .map(|(name, r)| {
                let s = spheres_of(r);
                let c = Contacts::find(&s, &walls);
                let overlaps = c.pairs.iter().map(|p| p.overlap_m / p.r_eff_m).collect();
                (
                    name.clone(),
                    bed::bed_statistics(&s, &c, &sampling, run.thresholds.slab_m),
                    overlaps,
                )
            })
            .collect();
        emit(
            "phi_profile",
            format!(
                "{case}: packing fraction in {:.1} mm slabs over the sampling box's x–y extent",
                run.thresholds.slab_m * 1e3
            ),
            &|p| {
                plots::line_plot(
                    p,
                    &LinePlot {
                        title: &format!("{case}: φ(z)"),
                        x_label: "z (m)",
                        y_label: "packing fraction",
                        log_y: false,
                        curves: banded(
                            CurveKind::PhiProfile,
                            beds.iter()
                                .map(|(name, b, _)| Curve::line(name.clone(), b.profile.clone()))
                                .collect(),
                        ),
                        band: None,
                        markers: false,
                    },
                )
            },
        )?;
        emit(
            "overlaps",
            format!("{case}: distribution of δ/R* over sphere–sphere contacts"),
            &|p| {
                let samples: Vec<(String, Vec<f64>)> = beds
                    .iter()
                    .map(|(n, _, o)| (n.clone(), o.clone()))
                    .collect();
                plots::histogram(p, &format!("{case}: overlaps δ/R*"), "δ/R*", &samples, 40)
            },
        )?;
    }
    if let (Some(_), Some(hydraulic)) = (
        run.scenario.discharge,
        orifice_hydraulic_diameter(&run.scenario),
    ) {
        let first = &run.records[0].1;
        let spheres = &run.scenario.spheres;
        let mean_d = 2.0 * spheres.iter().map(|s| s.radius_m).sum::<f64>() / spheres.len() as f64;
        let rho = run.scenario.particle_material.density_kg_m3;
        // Bulk density: the talus bed's packing fraction before the gate opens
        // is not stored, so the random-close-packing value 0.6 is used.
        let beverloo = discharge::beverloo_kg_s(
            0.6 * rho,
            run.scenario.gravity_m_s2.norm(),
            hydraulic,
            mean_d,
        );
        let fit = discharge::flow_rate(&first.samples);
        emit("discharge", format!(
            "{case}: discharged mass against time; Beverloo W = C ρ_b √g (D − k d)^2.5 with C = 0.58, k = 1.5, D = {:.1} mm (hydraulic diameter), ρ_b = 0.6 ρ: {:.4} kg/s",
            hydraulic * 1e3, beverloo
        ), &|p| {
            let mut c = banded(
                CurveKind::DischargedMass,
                curves(&|r| r.samples.iter().map(|s| (s.t_s, s.discharged_kg)).collect()),
            );
            if let Some(f) = fit {
                let (t0, t1) = f.window_s;
                let m0 = f.rate_kg_s * t0 + f.intercept_kg;
                c.push(Curve::line("Beverloo", vec![(t0, m0), (t1, m0 + beverloo * (t1 - t0))]));
            }
            plots::line_plot(
                p,
                &LinePlot {
                    title: &format!("{case}: discharged mass"),
                    x_label: "t (s)",
                    y_label: "discharged mass (kg)",
                    log_y: false,
                    curves: c,
                    band: None,
                    markers: false,
                },
            )
        })?;
    }
    if metrics.contains(&Metric::ContactTimeWall) {
        let s = &run.scenario;
        let m = &s.particle_material;
        let r = s.spheres.get(2).map_or(0.0, |x| x.radius_m);
        let mass = sphere_mass_kg(r, m.density_kg_m3);
        let e_star = s.sphere_pair.effective_youngs_pa;
        emit("impact_force", format!("{case}: sphere 2 on the floor: contact force (m dv/dt) against overlap, and Hertz F = 4/3 E* √r δ^1.5"), &|p| {
            let mut c = curves(&|rec| wall_force_overlap(rec, mass));
            let peak = c.iter().flat_map(|c| c.points.iter().map(|p| p.0)).fold(0.0, f64::max);
            c.push(Curve::line(
                "Hertz",
                (0..=50)
                    .map(|k| {
                        let d = peak * k as f64 / 50.0;
                        (d, 4.0 / 3.0 * e_star * r.sqrt() * d.powf(1.5))
                    })
                    .collect(),
            ));
            plots::line_plot(
                p,
                &LinePlot {
                    title: &format!("{case}: impact force against overlap"),
                    x_label: "overlap δ (m)",
                    y_label: "force (N)",
                    log_y: false,
                    curves: c,
                    band: None,
                    markers: false,
                },
            )
        })?;
    }
    Ok(images)
}

/// (δ, F) of sphere 2's floor contact, F = m dv_z/dt by central differences.
fn wall_force_overlap(record: &RunRecord, mass: f64) -> Vec<(f64, f64)> {
    let p: Vec<(f64, &Sphere)> = record
        .trajectories
        .iter()
        .filter(|t| t.id == 2)
        .map(|t| (t.t_s, &t.sphere))
        .collect();
    (1..p.len().saturating_sub(1))
        .filter_map(|k| {
            let overlap = impact::floor_overlap(&[p[k].1]);
            let dv = p[k + 1].1.velocity_m_s.z - p[k - 1].1.velocity_m_s.z;
            let dt = p[k + 1].0 - p[k - 1].0;
            (overlap > 0.0 && dt > 0.0).then_some((overlap, mass * dv / dt))
        })
        .collect()
}

/// 4A/P of the first orifice that is switched on at the end.
fn orifice_hydraulic_diameter(s: &Scenario) -> Option<f64> {
    final_walls(s).into_iter().find_map(|w| match w {
        WallGeometry::HoledPlate { hole, .. } => Some(match hole {
            Hole::Circle { radius_m } => 2.0 * radius_m,
            Hole::Rectangle { half_x_m, half_y_m } => {
                4.0 * (4.0 * half_x_m * half_y_m) / (4.0 * (half_x_m + half_y_m))
            }
        }),
        _ => None,
    })
}

fn trend_plots(dir: &Path, summary: &Summary, history: &History) -> Result<Vec<(String, String)>> {
    let mut images = Vec::new();
    for r in &summary.results {
        let column = format!("{}/{}", r.case, r.metric);
        let values = history.series(&column);
        let points: Vec<(f64, f64)> = values
            .iter()
            .enumerate()
            .filter_map(|(k, v)| v.map(|v| (k as f64 + 1.0, v)))
            .collect();
        if points.is_empty() {
            continue;
        }
        // The pass region against today's references: within the tolerance
        // of both.
        let band = match (r.yade, r.liggghts, r.tolerance) {
            (Some(y), Some(l), Some(tol)) => Some((y.max(l) - tol, y.min(l) + tol)),
            _ => None,
        };
        let file = format!("trend_{}_{}.png", r.case, r.metric);
        plots::line_plot(
            &dir.join(&file),
            &LinePlot {
                title: &column,
                x_label: "run",
                y_label: &format!("{} ({})", r.metric, r.unit),
                log_y: false,
                curves: vec![Curve::line(summary.engine.clone(), points)],
                band,
                markers: true,
            },
        )?;
        images.push((
            file,
            format!("{column} over the history, with the pass band of the current references"),
        ));
    }
    Ok(images)
}
