//! The contact-level benchmark suite, `talus validate --suite contact`:
//! the particle-impact tests of Chung & Ooi (2011), all eight, each impact
//! a scenario run on the chosen engine, its quantities gated against Hertz
//! theory, the rigid-body limits and the paper's digitized curves
//! (`paper`) with the tolerances of reference/contact.toml, which says how
//! each was derived, and beside LIGGGHTS' and YADE's runs of the same
//! impacts (`references`), against which the `liggghts` law is gated too.
//! The tests with tangential motion run under both tangential laws. And
//! the MFiX-DEM verification cases talus expresses (`mfix`), against
//! theory.
//!
//! This file holds the gate (tolerances, rows, figures) and the run;
//! `chung_ooi` and `mfix` the tests, `impact` one impact, `runner` where impacts
//! run, `paper` the curves, `references` the reference codes' stored runs.

mod chung_ooi;
pub mod impact;
mod mfix;
pub mod paper;
pub mod references;
pub mod runner;

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use self::impact::Impact;
use self::references::Outcomes;
use self::runner::Runner;
use super::{CaseSummary, EngineSetup, MetricResult, Summary, Verdict};
use crate::engine::gpu::context::GpuContext;
use crate::error::{Error, InputError, Result};
use crate::refcodes::Code;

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

/// How closely talus's `liggghts` law must reproduce a reference code's
/// stored run of the same impacts (reference/contact.toml `[agreement]`).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Agreement {
    /// max |talus − code| over a row's points, over max |code|, at most
    /// this on the CPU engine (f64)...
    pub relative: f64,
    /// ... and this on the GPU engine (f32).
    pub relative_f32: f64,
    /// The quantities gated (tolerance names); the others show the code's
    /// value only.
    pub quantities: Vec<String>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactThresholds {
    tolerances: BTreeMap<String, Tolerance>,
    /// By code name (liggghts, yade).
    #[serde(default)]
    agreement: BTreeMap<String, Agreement>,
}

/// The rows of the suite, collected as the tests run.
struct Gate<'a> {
    tolerances: &'a BTreeMap<String, Tolerance>,
    file: &'a Path,
    results: Vec<MetricResult>,
    /// Beside each row of `results`: its quantity (tolerance name) and the
    /// values it was computed from, one per impact.
    points: Vec<(String, Vec<f64>)>,
    figures: Vec<Figure>,
    /// The series name in the figures where a reference code's stored
    /// runs, not talus, are measured.
    code: Option<Code>,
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

/// A reference code's name in the report.
fn code_label(code: Code) -> &'static str {
    match code {
        Code::Liggghts => "LIGGGHTS (its hertz tangential history)",
        Code::Yade => "YADE (Ip2_FrictMat_FrictMat_MindlinPhys)",
    }
}

/// A row's metric without its law, and the law: `x [law]`.
fn split_law(metric: &str) -> (&str, &str) {
    metric
        .strip_suffix(']')
        .and_then(|m| m.rsplit_once(" ["))
        .unwrap_or((metric, ""))
}

impl<'a> Gate<'a> {
    fn new(
        tolerances: &'a BTreeMap<String, Tolerance>,
        file: &'a Path,
        code: Option<Code>,
    ) -> Self {
        Gate {
            tolerances,
            file,
            results: Vec::new(),
            points: Vec::new(),
            figures: Vec::new(),
            code,
        }
    }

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
        let label = match self.code {
            Some(code) => code_label(code).to_string(),
            None => format!("talus-{law} (the {law} law)"),
        };
        figure.series.push((label, talus));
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

    #[allow(clippy::too_many_arguments)]
    fn push(
        &mut self,
        case: &str,
        metric: String,
        (value, band): (f64, (f64, f64)),
        law: &str,
        (quantity, tol): (&str, &Tolerance),
        points: Vec<f64>,
        source: &str,
    ) {
        self.points.push((quantity.to_string(), points));
        let inside = band.0 <= value && value <= band.1;
        let gated = tol.laws.as_ref().is_none_or(|l| l.iter().any(|x| x == law));
        let (verdict, note) = match (inside, gated) {
            (true, _) => (Verdict::Pass, source.to_string()),
            (false, true) => (
                Verdict::Fail,
                format!(
                    "{source}: {value:.6e} outside [{:.6e}, {:.6e}]",
                    band.0, band.1
                ),
            ),
            (false, false) => {
                let gated_laws = tol.laws.as_deref().unwrap_or_default();
                let why = if gated_laws.is_empty() {
                    "reported, not gated (reference/contact.toml)".to_string()
                } else {
                    format!(
                        "not gated for the {law} law (reference/contact.toml: only {} meets it)",
                        gated_laws.join(", ")
                    )
                };
                (
                    Verdict::Pass,
                    format!(
                        "{source}: {value:.6e} outside [{:.6e}, {:.6e}]; {why}",
                        band.0, band.1
                    ),
                )
            }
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
            (quantity, &tol),
            vec![value],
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
        let points = pairs.iter().map(|(t, _)| *t).collect();
        self.push(
            case,
            metric,
            (error, (0.0, max)),
            law,
            (quantity, &tol),
            points,
            source,
        );
        Ok(())
    }
}

impl Gate<'_> {
    /// Adds a reference code's values, from its gate `theirs` run on the
    /// code's stored impacts, to every row (a curve's row: the code's
    /// summed error against the same reference), its series to the
    /// figures, and, for the quantities `agreement` lists, a row gating
    /// talus's `liggghts` law against the code point by point.
    fn compare_with(
        &mut self,
        code: Code,
        theirs: &Gate,
        agreement: Option<&Agreement>,
        f32_engine: bool,
    ) {
        let theirs_by_row: BTreeMap<(&str, &str), usize> = theirs
            .results
            .iter()
            .enumerate()
            .map(|(k, r)| ((r.case.as_str(), split_law(&r.metric).0), k))
            .collect();
        let mut added = Vec::new();
        // The rows the tests made (`points` is beside each), not the
        // agreement rows an earlier code's comparison added.
        let measured = self.points.len();
        for (k, row) in self.results.iter_mut().enumerate().take(measured) {
            let (base, law) = split_law(&row.metric);
            let Some(&j) = theirs_by_row.get(&(row.case.as_str(), base)) else {
                continue;
            };
            let value = theirs.results[j].talus.filter(|v| v.is_finite());
            match code {
                Code::Liggghts => row.liggghts = value,
                Code::Yade => row.yade = value,
            }
            if let (Some(y), Some(l)) = (row.yade, row.liggghts) {
                row.spread = Some((y - l).abs());
            }
            let (quantity, ours) = &self.points[k];
            let gated = agreement.is_some_and(|a| a.quantities.contains(quantity));
            if law != "liggghts" || !gated {
                continue;
            }
            let relative = agreement.map_or(0.0, |a| {
                if f32_engine {
                    a.relative_f32
                } else {
                    a.relative
                }
            });
            let (_, points) = &theirs.points[j];
            let case = row.case.clone();
            let metric = format!("{base} against {} [{law}]", code.name());
            if points.iter().any(|p| !p.is_finite()) {
                row.note
                    .push_str(&format!("; {} cannot express every impact", code.name()));
                continue;
            }
            // A quantity the theory row gates as zero to round-off (no
            // slip in test 7) has no scale to be relative to.
            let scale = points.iter().fold(0.0_f64, |m, p| m.max(p.abs()));
            let floor = self.tolerances.get(quantity).and_then(|t| t.absolute);
            if scale == 0.0 || floor.is_some_and(|f| scale <= f) {
                continue;
            }
            let deviation = ours
                .iter()
                .zip(points)
                .fold(0.0_f64, |m, (t, c)| m.max((t - c).abs()))
                / scale;
            let verdict = if deviation <= relative {
                Verdict::Pass
            } else {
                Verdict::Fail
            };
            let source = format!(
                "max |talus - {0}| / max |{0}| over the row's {1} impact(s), {0} as stored in reference/contact/",
                code.name(),
                points.len()
            );
            added.push(MetricResult {
                case,
                metric,
                unit: String::new(),
                talus: Some(deviation),
                yade: None,
                liggghts: None,
                spread: None,
                tolerance: Some(relative),
                theory: Some((0.0, relative)),
                note: match verdict {
                    Verdict::Pass => source,
                    _ => format!("{source}: {deviation:.3e} above {relative:.1e}"),
                },
                verdict,
                ensemble: None,
                realizations: None,
            });
        }
        self.results.extend(added);
        for figure in &theirs.figures {
            if let Some(ours) = self.figures.iter_mut().find(|f| f.title == figure.title) {
                ours.series.extend(figure.series.iter().skip(1).cloned());
            }
        }
    }
}

/// One test of the suite: its impacts run, their rows added.
type Test = fn(&mut Gate, &Runner) -> Result<()>;

/// The tests: a name, the cases its rows belong to, the test.
const TESTS: [(&str, &[&str], Test); 10] = [
    (
        "tests 1-2 (Hertz)",
        &[
            "chung-ooi-1-glass",
            "chung-ooi-1-limestone",
            "chung-ooi-2-aluminium-alloy",
            "chung-ooi-2-magnesium-alloy",
        ],
        chung_ooi::hertz_tests,
    ),
    (
        "test 3 (restitution)",
        &["chung-ooi-3-aluminium-oxide", "chung-ooi-3-cast-iron"],
        chung_ooi::restitution_test,
    ),
    (
        "test 4 (oblique)",
        &["chung-ooi-4-aluminium-oxide"],
        chung_ooi::oblique_test,
    ),
    (
        "test 5 (tangential velocity)",
        &["chung-ooi-5-steel", "chung-ooi-5-polyethylene"],
        chung_ooi::tangential_velocity_test,
    ),
    (
        "test 6 (spin)",
        &["chung-ooi-6-aluminium-alloy", "chung-ooi-6-nylon"],
        chung_ooi::spin_test,
    ),
    (
        "test 7 (no slip)",
        &["chung-ooi-7-aluminium-alloy", "chung-ooi-7-copper"],
        chung_ooi::no_slip_test,
    ),
    (
        "test 8 (a large, dense sphere)",
        &["chung-ooi-8-aluminium-alloy", "chung-ooi-8-nylon"],
        chung_ooi::large_sphere_test,
    ),
    (
        "MFiX-DEM bouncing particle",
        &["mfix-bounce"],
        mfix::bounce_test,
    ),
    (
        "MFiX-DEM stacked particles",
        &["mfix-stack"],
        mfix::stack_test,
    ),
    (
        "MFiX-DEM slide to roll",
        &["mfix-slide-to-roll"],
        mfix::slide_to_roll_test,
    ),
];

/// Every case of the suite, in order.
pub fn cases() -> Vec<&'static str> {
    TESTS
        .iter()
        .flat_map(|(_, cases, _)| cases.iter().copied())
        .collect()
}

/// Runs every test with a case in `only` (all where None) on `runner`,
/// adding the rows of those cases to `gate`; the cases, with each test's
/// time shared among its cases.
fn run_tests(
    gate: &mut Gate,
    runner: &Runner,
    only: Option<&[String]>,
    progress: &dyn Fn(&str),
) -> Result<Vec<CaseSummary>> {
    let chosen = |case: &str| only.is_none_or(|o| o.iter().any(|c| c == case));
    let mut cases = Vec::new();
    for (name, its_cases, test) in TESTS {
        if !its_cases.iter().any(|c| chosen(c)) {
            continue;
        }
        progress(name);
        let at = std::time::Instant::now();
        let first = gate.results.len();
        test(gate, runner)?;
        // A test of two materials runs both; only the chosen case's rows
        // are kept.
        let mut k = first;
        while k < gate.results.len() {
            if chosen(&gate.results[k].case) {
                k += 1;
            } else {
                gate.results.remove(k);
                gate.points.remove(k);
            }
        }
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
    Ok(cases)
}

fn load_thresholds(file: &Path) -> Result<ContactThresholds> {
    let text = std::fs::read_to_string(file).map_err(|e| Error::io(file, e))?;
    let thresholds: ContactThresholds = toml::from_str(&text)
        .map_err(|e| crate::error::toml_error(file, &text, &e, "see the file's header"))?;
    if let Some(code) = thresholds
        .agreement
        .keys()
        .find(|k| !Code::ALL.iter().any(|c| c.name() == k.as_str()))
    {
        return Err(Error::Input(InputError::key(
            file,
            &format!("agreement.{code}"),
            "not a reference code",
            "name liggghts or yade",
        )));
    }
    Ok(thresholds)
}

/// Every distinct impact the suite runs (under one law: the reference
/// codes have their own), in the order it runs them, for `talus reference
/// --suite contact`.
pub fn impacts(thresholds_file: &Path) -> Result<Vec<Impact>> {
    let thresholds = load_thresholds(thresholds_file)?;
    let mut gate = Gate::new(&thresholds.tolerances, thresholds_file, None);
    let runner = Runner::Collect(Default::default());
    run_tests(&mut gate, &runner, None, &|_| {})?;
    let Runner::Collect(collected) = runner else {
        unreachable!("made above")
    };
    let mut seen = std::collections::BTreeSet::new();
    Ok(collected
        .into_inner()
        .into_iter()
        .filter(|i| seen.insert(i.key()))
        .collect())
}

/// Runs the suite (or its cases in `only`) on `engine`, gated by the
/// tolerances of `thresholds_file` (reference/contact.toml), beside the
/// reference codes' runs stored in the folder `references::FOLDER` next to
/// it, where they exist.
pub fn validate(
    engine: &EngineSetup,
    thresholds_file: &Path,
    only: Option<&[String]>,
    progress: &dyn Fn(&str),
) -> Result<Summary> {
    let started = std::time::Instant::now();
    let thresholds = load_thresholds(thresholds_file)?;
    let known = cases();
    if let Some(unknown) = only
        .unwrap_or_default()
        .iter()
        .find(|c| !known.contains(&c.as_str()))
    {
        return Err(Error::Input(InputError::key(
            Path::new("--cases"),
            unknown,
            "not a case of the contact suite",
            format!("give some of: {}", known.join(", ")),
        )));
    }
    let dir = thresholds_file.parent().unwrap_or(Path::new("."));
    // The reference codes' rows first: their stored runs, measured as
    // talus's are (a stale file, one that lacks an impact, stops here).
    let mut theirs = Vec::new();
    let mut provenance = Vec::new();
    for code in Code::ALL {
        if let Some(outcomes) = Outcomes::load(dir, code)? {
            provenance.push(format!(
                "{} ({}, {})",
                code.name(),
                outcomes.provenance.version,
                outcomes.provenance.date
            ));
            let mut gate = Gate::new(&thresholds.tolerances, thresholds_file, Some(code));
            run_tests(&mut gate, &Runner::Stored(code, outcomes), only, &|_| {})?;
            theirs.push((code, gate));
        }
    }
    let mut gate = Gate::new(&thresholds.tolerances, thresholds_file, None);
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
    let cases = run_tests(&mut gate, &runner, only, progress)?;
    for (code, reference) in &theirs {
        let agreement = thresholds.agreement.get(code.name());
        gate.compare_with(*code, reference, agreement, engine_name == "gpu");
    }
    Ok(Summary {
        date: humantime::format_rfc3339_seconds(std::time::SystemTime::now()).to_string(),
        commit: super::run::git_commit(dir),
        machine: super::run::machine(),
        engine: engine_name.to_string(),
        device,
        cases,
        results: gate.results,
        wall_time_s: started.elapsed().as_secs_f64(),
        references: format!(
            "theory and Chung & Ooi (2011), tolerances {}; stored runs: {}",
            thresholds_file.display(),
            if provenance.is_empty() {
                "none".to_string()
            } else {
                provenance.join(", ")
            }
        ),
        false_alarm_rate: 0.0,
        alpha_per_metric: 0.0,
        suite: Some(super::Suite::Contact),
        figures: gate.figures,
    })
}
