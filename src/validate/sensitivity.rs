//! `talus sensitivity`: the gate's power, measured. Each perturbation of
//! talus's physics (the references are never touched) runs the ensemble
//! cases of a suite; for every metric the table gives the observed shift of
//! talus's mean in standard errors of the shift, whether validate fails the
//! metric, and the smallest shift of talus's mean the gate detects with
//! 95 % probability (from the unperturbed run: the distance to the edge of
//! the references' envelope plus (t(1 − α_m/2, ν) + t(0.95, ν)) SE).

use std::fmt::Write as _;

use serde::{Deserialize, Serialize};

use super::perturbation::{Change, Perturbation, Property};
use super::statistics::{minimum_detectable_effect, Summary as Stats};
use super::{validate, CaseRuns, MetricResult, Options, Summary, Verdict};
use crate::error::Result;

/// The perturbations of issue #22: friction and restitution ×0.8 and ×1.2,
/// Young's modulus ×2 and ×0.5, the time step ×2, each alone.
pub fn standard_perturbations() -> Vec<Perturbation> {
    let scale = |property, f| Perturbation {
        property,
        change: Change::Scale(f),
    };
    vec![
        scale(Property::Friction, 0.8),
        scale(Property::Friction, 1.2),
        scale(Property::Restitution, 0.8),
        scale(Property::Restitution, 1.2),
        scale(Property::YoungsModulus, 2.0),
        scale(Property::YoungsModulus, 0.5),
        scale(Property::TimeStep, 2.0),
    ]
}

/// One metric's response to one perturbation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Response {
    pub perturbation: String,
    pub case: String,
    pub metric: String,
    /// Perturbed talus mean − unperturbed, in the metric's units (ln units
    /// on the log scale).
    pub shift: f64,
    /// The shift over the standard error of the difference of the two
    /// talus ensembles (None: one realization each, no standard error).
    pub shift_se: Option<f64>,
    pub failed: bool,
}

/// One metric's detection limits, from the unperturbed run.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Limits {
    pub case: String,
    pub metric: String,
    pub unit: String,
    pub log_scale: bool,
    pub talus_mean: f64,
    /// The shift of talus's mean down and up detected with 95 % probability.
    pub detectable_down: f64,
    pub detectable_up: f64,
}

#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Sensitivity {
    pub baseline: Summary,
    pub limits: Vec<Limits>,
    pub responses: Vec<Response>,
    /// Per perturbation: the metrics that failed.
    pub detected_by: Vec<(String, Vec<String>)>,
    /// How many perturbations the run was asked for: more than
    /// `detected_by` holds while it is still running.
    #[serde(default)]
    pub planned: usize,
    pub wall_time_s: f64,
}

/// Runs the unperturbed ensemble cases, then each perturbation; returns
/// the table's data and the unperturbed runs (for a report). `finished`
/// sees the table so far after each perturbation, so that a run of hours
/// stopped part way leaves what it measured.
pub fn run(
    options: &Options,
    perturbations: &[Perturbation],
    progress: &(dyn Fn(&str, u64, u64) + Sync),
    finished: &mut dyn FnMut(&Sensitivity) -> Result<()>,
) -> Result<(Sensitivity, Vec<CaseRuns>)> {
    let started = std::time::Instant::now();
    let plain = Options {
        perturbation: None,
        ..options.clone_setup()
    };
    let (baseline, baseline_runs) = validate(&plain, &|case, step, steps| {
        progress(&format!("unperturbed {case}"), step, steps)
    })?;
    let limits = baseline
        .results
        .iter()
        .filter_map(|r| limits_of(r, baseline.alpha_per_metric))
        .collect();
    let mut sensitivity = Sensitivity {
        baseline,
        limits,
        responses: Vec::new(),
        detected_by: Vec::new(),
        planned: perturbations.len(),
        wall_time_s: 0.0,
    };
    for p in perturbations {
        let o = Options {
            perturbation: Some(*p),
            ..options.clone_setup()
        };
        let label = p.to_string();
        let (perturbed, _) = validate(&o, &|case, step, steps| {
            progress(&format!("{label} {case}"), step, steps)
        })?;
        let mut failed = Vec::new();
        for (r, b) in perturbed.results.iter().zip(&sensitivity.baseline.results) {
            if r.verdict == Verdict::Fail {
                failed.push(format!("{}/{}", r.case, r.metric));
            }
            let (Some(e), Some(be)) = (&r.ensemble, &b.ensemble) else {
                continue;
            };
            let shift = e.talus.mean - be.talus.mean;
            let se = (e.talus.se().powi(2) + be.talus.se().powi(2)).sqrt();
            sensitivity.responses.push(Response {
                perturbation: label.clone(),
                case: r.case.clone(),
                metric: r.metric.clone(),
                shift,
                shift_se: (se > 0.0 && se.is_finite()).then(|| shift / se),
                failed: r.verdict == Verdict::Fail,
            });
        }
        sensitivity.detected_by.push((label, failed));
        sensitivity.wall_time_s = started.elapsed().as_secs_f64();
        finished(&sensitivity)?;
    }
    sensitivity.wall_time_s = started.elapsed().as_secs_f64();
    Ok((sensitivity, baseline_runs))
}

fn limits_of(r: &MetricResult, alpha: f64) -> Option<Limits> {
    let e = r.ensemble.as_ref()?;
    let (hi, lo): (&Stats, &Stats) = if e.yade.mean >= e.liggghts.mean {
        (&e.yade, &e.liggghts)
    } else {
        (&e.liggghts, &e.yade)
    };
    let borrowed = super::statistics::spread_source(&[&e.talus, &e.yade, &e.liggghts]);
    Some(Limits {
        case: r.case.clone(),
        metric: r.metric.clone(),
        unit: r.unit.clone(),
        log_scale: e.log_scale,
        talus_mean: e.talus.mean,
        detectable_up: (hi.mean + e.margin - e.talus.mean).max(0.0)
            + minimum_detectable_effect(&e.talus, hi, borrowed, alpha),
        detectable_down: (e.talus.mean - lo.mean + e.margin).max(0.0)
            + minimum_detectable_effect(&e.talus, lo, borrowed, alpha),
    })
}

/// The table's content, for the Markdown the command prints and the
/// report's HTML.
pub struct Table {
    pub caption: String,
    pub header: Vec<String>,
    /// (text, bold: validate fails the metric) per cell.
    pub rows: Vec<Vec<(String, bool)>>,
    /// Per perturbation: which metrics detected it.
    pub verdicts: Vec<String>,
    pub closing: String,
}

pub fn table(s: &Sensitivity) -> Table {
    let perturbations: Vec<&str> = s.detected_by.iter().map(|(p, _)| p.as_str()).collect();
    let caption = format!(
        "Observed shift of talus's mean in standard errors of the shift (bold: validate fails the metric); detectable: the shift of talus's mean, down / up, that the gate detects with 95 % probability (α_m = {:.2e}, from the unperturbed run's {} realizations per case).",
        s.baseline.alpha_per_metric,
        s.baseline
            .cases
            .iter()
            .map(|c| format!("{} {}", c.case, c.talus_realizations))
            .collect::<Vec<_>>()
            .join(", ")
    );
    let mut header: Vec<String> = ["case", "metric", "talus mean", "detectable down / up"]
        .map(String::from)
        .to_vec();
    header.extend(perturbations.iter().map(|p| p.to_string()));
    let rows = s
        .limits
        .iter()
        .map(|l| {
            let relative = |d: f64| {
                if l.log_scale {
                    format!("×{:.2}", d.exp())
                } else {
                    format!("{d:.2e} ({:.1} %)", 100.0 * d / l.talus_mean.abs())
                }
            };
            let mean = if l.log_scale {
                format!("{:.3e} {}", l.talus_mean.exp(), l.unit)
            } else {
                format!("{:.4e} {}", l.talus_mean, l.unit)
            };
            let mut row = vec![
                (l.case.clone(), false),
                (l.metric.clone(), false),
                (mean, false),
                (
                    format!(
                        "{} / {}",
                        relative(l.detectable_down),
                        relative(l.detectable_up)
                    ),
                    false,
                ),
            ];
            row.extend(perturbations.iter().map(|p| {
                s.responses
                    .iter()
                    .find(|r| r.perturbation == *p && r.case == l.case && r.metric == l.metric)
                    .map_or(("n/a".into(), false), |r| {
                        let text = r
                            .shift_se
                            .map_or("n/a (no SE)".into(), |z| format!("{z:+.1}"));
                        (text, r.failed)
                    })
            }));
            row
        })
        .collect();
    let verdicts = s
        .detected_by
        .iter()
        .map(|(p, failed)| {
            if failed.is_empty() {
                format!("{p}: not detected (no metric fails)")
            } else {
                format!("{p}: detected by {}", failed.join(", "))
            }
        })
        .collect();
    let partial = if s.detected_by.len() < s.planned {
        format!(
            " PARTIAL: {} of {} perturbations done so far.",
            s.detected_by.len(),
            s.planned
        )
    } else {
        String::new()
    };
    let closing = format!(
        "Unperturbed run: {}; {:.0} s in all.{partial}",
        if s.baseline.passed() {
            "passes"
        } else {
            "FAILS (the table's verdicts then say little)"
        },
        s.wall_time_s
    );
    Table {
        caption,
        header,
        rows,
        verdicts,
        closing,
    }
}

/// The table as Markdown (what the command prints and writes).
pub fn table_markdown(s: &Sensitivity) -> String {
    let table = table(s);
    let mut t = String::new();
    let _ = writeln!(t, "{}\n", table.caption);
    let _ = writeln!(t, "| {} |", table.header.join(" | "));
    let _ = writeln!(t, "|{}", "---|".repeat(table.header.len()));
    for row in &table.rows {
        let cells: Vec<String> = row
            .iter()
            .map(|(text, bold)| {
                if *bold {
                    format!("**{text}**")
                } else {
                    text.clone()
                }
            })
            .collect();
        let _ = writeln!(t, "| {} |", cells.join(" | "));
    }
    let _ = writeln!(t);
    for v in &table.verdicts {
        let _ = writeln!(t, "- {v}");
    }
    let _ = writeln!(t, "\n{}", table.closing);
    t
}
