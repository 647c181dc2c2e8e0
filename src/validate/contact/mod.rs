//! The contact-level benchmark suite, `talus validate --suite contact`:
//! the particle-impact tests of Chung & Ooi (2011) that one material per
//! scenario can express (1, 2, 3, 4, 6 and 7; test 5 (10 µm spheres) and
//! test 8 (two materials) are not run yet), each impact a scenario run on
//! the chosen engine, its quantities gated against Hertz theory, the
//! rigid-body limits and the paper's digitized curves (`paper`) with the
//! tolerances of reference/contact.toml, which says how each was derived.
//! The tests with tangential motion run under both tangential laws.
//!
//! This file holds the gate (tolerances, rows, figures) and the run;
//! `chung_ooi` the tests, `impact` one impact, `paper` the curves.

mod chung_ooi;
pub mod impact;
pub mod paper;

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use self::impact::Runner;
use super::{CaseSummary, EngineSetup, MetricResult, Summary, Verdict};
use crate::engine::gpu::context::GpuContext;
use crate::error::{Error, InputError, Result};

/// One tolerance of reference/contact.toml.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Tolerance {
    /// |talus − reference| / |reference| at most this.
    pub relative: Option<f64>,
    /// |talus − reference| at most this.
    pub absolute: Option<f64>,
    /// A curve: Σ|talus − paper| / Σ|paper| at most this.
    pub summed: Option<f64>,
    /// The tangential laws gated (default: both); the others' values are
    /// reported only.
    pub laws: Option<Vec<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactThresholds {
    tolerances: BTreeMap<String, Tolerance>,
}

/// The rows of the suite, collected as the tests run.
struct Gate<'a> {
    tolerances: &'a BTreeMap<String, Tolerance>,
    file: &'a Path,
    results: Vec<MetricResult>,
    figures: Vec<Figure>,
}

/// A curve of the suite for the report: the paper's points and talus's
/// under each law, against the same x.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Figure {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// (label, points): the paper first, then talus per law.
    pub series: Vec<(String, Vec<(f64, f64)>)>,
}

impl Gate<'_> {
    /// Adds talus's points under `law` to the figure `title` (made, with
    /// the paper's points, on first use).
    fn figure(
        &mut self,
        (title, x_label, y_label): (&str, &str, &str),
        law: &str,
        talus: Vec<(f64, f64)>,
        paper: &[(f64, f64)],
    ) {
        if !self.figures.iter().any(|f| f.title == title) {
            self.figures.push(Figure {
                title: title.to_string(),
                x_label: x_label.to_string(),
                y_label: y_label.to_string(),
                series: vec![("paper (Chung & Ooi 2011)".to_string(), paper.to_vec())],
            });
        }
        let figure = self
            .figures
            .iter_mut()
            .find(|f| f.title == title)
            .expect("made above");
        figure
            .series
            .push((format!("talus-{law} (the {law} law)"), talus));
    }

    fn tolerance(&self, quantity: &str) -> Result<&Tolerance> {
        self.tolerances.get(quantity).ok_or_else(|| {
            Error::Input(InputError::key(
                self.file,
                &format!("tolerances.{quantity}"),
                "missing: the contact suite gates this quantity",
                "add it (see the file's header for how each tolerance is derived)",
            ))
        })
    }

    fn push(
        &mut self,
        case: &str,
        metric: String,
        (value, band): (f64, (f64, f64)),
        law: &str,
        tol: &Tolerance,
        source: &str,
    ) {
        let inside = band.0 <= value && value <= band.1;
        let gated = tol.laws.as_ref().is_none_or(|l| l.iter().any(|x| x == law));
        let (verdict, note) = match (inside, gated) {
            (true, _) => (Verdict::Pass, source.to_string()),
            (false, true) => (
                Verdict::Fail,
                format!("{source}: {value:.6e} outside [{:.6e}, {:.6e}]", band.0, band.1),
            ),
            (false, false) => (
                Verdict::Pass,
                format!(
                    "{source}: {value:.6e} outside [{:.6e}, {:.6e}]; not gated for the {law} law (reference/contact.toml: only {} meets it)",
                    band.0,
                    band.1,
                    tol.laws.as_deref().unwrap_or_default().join(", ")
                ),
            ),
        };
        self.results.push(MetricResult {
            case: case.to_string(),
            metric,
            unit: String::new(),
            talus: Some(value),
            yade: None,
            liggghts: None,
            spread: None,
            tolerance: Some(band.1 - band.0),
            theory: Some(band),
            verdict,
            note,
            ensemble: None,
            realizations: None,
        });
    }

    /// A value against a reference with the tolerance of `quantity`, as
    /// the row `label`.
    fn value(
        &mut self,
        case: &str,
        (quantity, label): (&str, &str),
        law: &str,
        value: f64,
        reference: f64,
        source: &str,
    ) -> Result<()> {
        let tol = self.tolerance(quantity)?.clone();
        let half = tol.absolute.unwrap_or(0.0) + tol.relative.unwrap_or(0.0) * reference.abs();
        let metric = format!("{label} [{law}]");
        self.push(
            case,
            metric,
            (value, (reference - half, reference + half)),
            law,
            &tol,
            source,
        );
        Ok(())
    }

    /// A curve's summed error against its reference points.
    fn curve(
        &mut self,
        case: &str,
        quantity: &str,
        law: &str,
        pairs: &[(f64, f64)],
        source: &str,
    ) -> Result<()> {
        let tol = self.tolerance(quantity)?.clone();
        let max = tol.summed.unwrap_or(0.0);
        let error: f64 = pairs.iter().map(|(t, p)| (t - p).abs()).sum::<f64>()
            / pairs.iter().map(|(_, p)| p.abs()).sum::<f64>();
        let metric = format!("{quantity} summed error [{law}]");
        self.push(case, metric, (error, (0.0, max)), law, &tol, source);
        Ok(())
    }
}

/// One test of the suite: its impacts run, their rows added.
type Test = fn(&mut Gate, &Runner) -> Result<()>;

/// Runs the suite on `engine`, gated by the tolerances of `thresholds_file`
/// (reference/contact.toml).
pub fn validate(
    engine: &EngineSetup,
    thresholds_file: &Path,
    progress: &dyn Fn(&str),
) -> Result<Summary> {
    let started = std::time::Instant::now();
    let text =
        std::fs::read_to_string(thresholds_file).map_err(|e| Error::io(thresholds_file, e))?;
    let thresholds: ContactThresholds = toml::from_str(&text).map_err(|e| {
        crate::error::toml_error(thresholds_file, &text, &e, "see the file's header")
    })?;
    let mut gate = Gate {
        tolerances: &thresholds.tolerances,
        file: thresholds_file,
        results: Vec::new(),
        figures: Vec::new(),
    };
    let tests: [(&str, Test); 6] = [
        ("tests 1-2 (Hertz)", chung_ooi::hertz_tests),
        ("test 3 (restitution)", chung_ooi::restitution_test),
        ("test 4 (oblique)", chung_ooi::oblique_test),
        ("test 6 (spin)", chung_ooi::spin_test),
        ("test 7 (no slip)", chung_ooi::no_slip_test),
        (
            "test 8 (a large, dense sphere)",
            chung_ooi::large_sphere_test,
        ),
    ];
    let (runner, engine_name, device) = match engine {
        EngineSetup::Cpu { threads } => {
            let pool = super::run::worker_pool(*threads)?;
            let device = format!("{} threads", pool.current_num_threads());
            (Runner::Cpu(pool), "cpu", device)
        }
        EngineSetup::Gpu => {
            let ctx = GpuContext::new()?;
            let device = ctx.describe();
            (Runner::Gpu(Box::new(ctx)), "gpu", device)
        }
    };
    let engine = &runner;
    let mut cases = Vec::new();
    for (name, test) in tests {
        progress(name);
        let at = std::time::Instant::now();
        let first = gate.results.len();
        test(&mut gate, engine)?;
        let mut seen: Vec<&str> = Vec::new();
        for r in &gate.results[first..] {
            if !seen.contains(&r.case.as_str()) {
                seen.push(&r.case);
            }
        }
        let share = at.elapsed().as_secs_f64() / seen.len().max(1) as f64;
        cases.extend(seen.iter().map(|case| CaseSummary {
            case: case.to_string(),
            scenario: format!("{name}, built by validate::contact"),
            wall_time_s: share,
            perturbed: None,
            talus_realizations: 1,
            first_realization: 0,
            reference_realizations: 0,
        }));
    }
    Ok(Summary {
        date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        commit: super::run::git_commit(thresholds_file.parent().unwrap_or(Path::new("."))),
        machine: super::run::machine(),
        engine: engine_name.to_string(),
        device,
        cases,
        results: gate.results,
        wall_time_s: started.elapsed().as_secs_f64(),
        references: format!(
            "theory and Chung & Ooi (2011), tolerances {}",
            thresholds_file.display()
        ),
        false_alarm_rate: 0.0,
        alpha_per_metric: 0.0,
        suite: Some(super::Suite::Contact),
        figures: gate.figures,
    })
}
