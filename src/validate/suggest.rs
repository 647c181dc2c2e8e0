//! `talus thresholds suggest`: a case's thresholds table proposed from its
//! stored references alone (never from talus's values), each number
//! commented with how it was derived, for the user to read and keep.
//!
//! - One realization per code (a deterministic case): every metric the
//!   scenario can produce and both references give, with the rule
//!   max(floor, 3 × |YADE − LIGGGHTS|); the floor is 1 % of the references'
//!   mean magnitude (the smallest difference judged), and the input
//!   restitution is a theory band for the restitution metrics.
//! - K >= 3 realizations per code (an ensemble): `realizations = K` and the
//!   statistical rule (`{}`: the envelope of the two codes' means and
//!   Welch's test at the suite's false-alarm rate), the references' means
//!   and standard errors as comments; ke_final_J on the log scale.
//!
//! Bed metrics get a sampling box: the box the references' final spheres
//! span, shrunk by 2 d_max from its sides, its floor and the free surface
//! (as the stored cases' boxes); none when that leaves no room.

use std::fmt::Write as _;
use std::path::Path;

use super::case_metrics::{Evaluated, Metric};
use super::statistics::Summary;
use crate::error::{Error, InputError, Location, Result};
use crate::metrics::bed::SamplingBox;
use crate::physics::Vec3;
use crate::record::RunRecord;
use crate::refcodes::reference::{self, Storage};
use crate::refcodes::Code;
use crate::scenario::{LoadOptions, Scenario};

/// The metrics proposed, in this order: duplicates (the coordination
/// without rattlers, the discharged mass) and extremes over contacts (a
/// maximum moves as much between realizations as any change of physics) are
/// left out.
const PROPOSED: &[Metric] = &[
    Metric::RestitutionPair,
    Metric::RestitutionWall,
    Metric::ContactTimePair,
    Metric::ContactTimeWall,
    Metric::PeakOverlapPair,
    Metric::PeakOverlapWall,
    Metric::EnergyDrift,
    Metric::PhiCentral,
    Metric::CoordinationCentral,
    Metric::CoordinationAll,
    Metric::OverlapMeanRel,
    Metric::OverlapP95Rel,
    Metric::WallOverlapMeanRel,
    Metric::WallOverlapP95Rel,
    Metric::BedHeight,
    Metric::FinalKineticEnergy,
    Metric::KineticEnergyHalfTime,
    Metric::DischargeRate,
];

/// Fewest spheres for bed metrics: below it a "bed" has no bulk.
const MIN_BED_SPHERES: usize = 50;

/// The realizations each code stores for the case (folders r00, r01, … or
/// one run), the same count required of both.
fn stored_realizations(case_dir: &Path) -> Result<u32> {
    let count = |code: Code| -> u32 {
        let dir = case_dir.join(code.name());
        if dir.join("meta.toml").is_file() {
            return 1;
        }
        (0..)
            .take_while(|k| dir.join(format!("r{k:02}")).join("meta.toml").is_file())
            .count() as u32
    };
    let (l, y) = (count(Code::Liggghts), count(Code::Yade));
    let dir = case_dir.display();
    match (l, y) {
        (0, _) | (_, 0) => Err(Error::Input(InputError::new(
            case_dir,
            Location::File,
            format!(
                "no stored reference of {} in {dir}",
                if l == 0 { "liggghts" } else { "yade" }
            ),
            "run `talus reference` on the case first",
        ))),
        (l, y) if l != y => Err(Error::Input(InputError::new(
            case_dir,
            Location::File,
            format!("liggghts stores {l} realization(s) and yade {y}"),
            "store the same realizations of both (talus reference CASE --realizations K)",
        ))),
        (2, _) => Err(Error::Input(InputError::new(
            case_dir,
            Location::File,
            "2 realizations: an ensemble's spread needs at least 3".to_string(),
            "store 1, or 3 or more (talus reference CASE --realizations 8)",
        ))),
        (k, _) => Ok(k),
    }
}

/// The sampling box proposed for the final states: what the spheres span,
/// less 2 d_max on every side (the top from the lowest free surface).
fn proposed_box(finals: &[&RunRecord]) -> Option<SamplingBox> {
    let mut lo = Vec3::repeat(f64::INFINITY);
    let mut hi = Vec3::repeat(f64::NEG_INFINITY);
    let mut surface = f64::INFINITY;
    let mut d_max: f64 = 0.0;
    for record in finals {
        let spheres: Vec<_> = record.final_state.spheres.iter().map(|(_, s)| *s).collect();
        if spheres.len() < MIN_BED_SPHERES {
            return None;
        }
        for s in &spheres {
            lo = lo.inf(&(s.position_m - Vec3::repeat(s.radius_m)));
            hi = hi.sup(&(s.position_m + Vec3::repeat(s.radius_m)));
            d_max = d_max.max(2.0 * s.radius_m);
        }
        surface = surface.min(crate::metrics::bed::free_surface_m(&spheres)?);
    }
    let margin = Vec3::repeat(2.0 * d_max);
    let (min_m, mut max_m) = (lo + margin, hi - margin);
    max_m.z = max_m.z.min(surface - 2.0 * d_max);
    (0..3)
        .all(|a| max_m[a] > min_m[a])
        .then_some(SamplingBox { min_m, max_m })
}

/// Three significant digits, in a form TOML reads back.
fn num(x: f64) -> String {
    if x == 0.0 {
        "0.0".into()
    } else {
        format!("{x:.3e}")
    }
}

/// A number that must hold the value it rounds (a box corner): shortest
/// round trip.
fn exact(x: f64) -> String {
    let s = format!("{x:?}");
    if s.contains('.') || s.contains('e') {
        s
    } else {
        format!("{s}.0")
    }
}

/// The thresholds table proposed for the case in `case_dir` (its
/// scenario.toml and stored references), as TOML text with comments.
pub fn suggest(case: &str, case_dir: &Path) -> Result<String> {
    let path = case_dir.join("scenario.toml");
    let k = stored_realizations(case_dir)?;
    let storage = Storage::of(k);
    let mut scenarios = Vec::new();
    let (mut liggghts, mut yade) = (Vec::new(), Vec::new());
    for realization in 0..k {
        let scenario = Scenario::load(
            &path,
            LoadOptions {
                realization,
                ..LoadOptions::default()
            },
        )?;
        liggghts.push(reference::load_in(&scenario, Code::Liggghts, storage)?.record);
        yade.push(reference::load_in(&scenario, Code::Yade, storage)?.record);
        scenarios.push(scenario);
    }
    let finals: Vec<&RunRecord> = liggghts.iter().chain(&yade).collect();
    let sampling = proposed_box(&finals);
    let boxed = sampling.map(|b| (b.min_m, b.max_m));
    let slab_m = 0.001;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Proposed by `talus thresholds suggest {case}` from the stored references\n# ({k} realization(s) of LIGGGHTS and of YADE; talus's values are not read).\n# Read every line before keeping it: the numbers are the references'\n# agreement, not what the physics guarantees.\n[cases.{case}]"
    );
    if k == 1 && scenarios[0].spheres.len() >= MIN_BED_SPHERES {
        let _ = writeln!(
            out,
            "# WARNING: {} spheres from one realization per code. A pour or a\n# discharge is chaotic: one run of each code says little, and talus's\n# run may fall outside these tolerances by chance. Store an ensemble\n# instead (talus reference {case} --realizations 8) and suggest again.",
            scenarios[0].spheres.len()
        );
    }
    if k > 1 {
        let _ = writeln!(
            out,
            "# An ensemble: each metric is compared as a distribution (the envelope\n# of the two codes' means, Welch's test at the suite's false-alarm rate).\nrealizations = {k}"
        );
    }
    if let Some(b) = sampling {
        let corner = |v: Vec3| format!("[{}, {}, {}]", exact(v.x), exact(v.y), exact(v.z));
        let _ = writeln!(
            out,
            "# The box the final spheres span, less 2 d_max from each side, the\n# floor and the lowest free surface; phi(z) in 1 mm slabs.\nsampling_box_min_m = {}\nsampling_box_max_m = {}\nslab_m = {}",
            corner(b.min_m),
            corner(b.max_m),
            exact(slab_m)
        );
    }
    let _ = writeln!(out, "[cases.{case}.metrics]");
    // The input restitution of the two impacts the metrics time: spheres 0
    // and 1, and sphere 2 on the floor (the first wall facing up).
    let first = &scenarios[0];
    let material = |id: usize| first.sphere_materials.get(id).map(|&m| m as usize);
    let pair_restitution = match (material(0), material(1)) {
        (Some(a), Some(b)) => first.sphere_pair(a, b).restitution,
        _ => f64::NAN,
    };
    let wall_restitution = first
        .walls
        .iter()
        .find(|w| matches!(w.geometry, crate::physics::walls::WallGeometry::HalfSpace { normal, .. } if normal.z > 0.5))
        .zip(material(2))
        .map_or(f64::NAN, |(w, m)| w.pairs[m].restitution);
    let mut proposed = 0;
    for &metric in PROPOSED {
        // A bed metric needs a bed: the sampling box, or for the free
        // surface enough spheres to have one.
        let few = scenarios[0].spheres.len() < MIN_BED_SPHERES;
        if (metric.needs_sampling_box() && sampling.is_none())
            || (metric == Metric::BedHeight && few)
        {
            continue;
        }
        if let Some(why) = metric.unavailable(&scenarios[0], boxed) {
            let _ = writeln!(out, "# {}: not proposed ({why})", metric.name());
            continue;
        }
        let values = |records: &[RunRecord]| -> std::result::Result<Vec<f64>, String> {
            records
                .iter()
                .zip(&scenarios)
                .map(|(r, s)| Evaluated::new(s, r, sampling, slab_m).value(metric))
                .collect()
        };
        let (l, y) = match (values(&liggghts), values(&yade)) {
            (Ok(l), Ok(y)) if l.iter().chain(&y).all(|v| v.is_finite()) => (l, y),
            (Err(why), _) | (_, Err(why)) => {
                let _ = writeln!(out, "# {}: not proposed ({why})", metric.name());
                continue;
            }
            _ => {
                let _ = writeln!(
                    out,
                    "# {}: not proposed (a reference's value is not finite)",
                    metric.name()
                );
                continue;
            }
        };
        let name = metric.name();
        let unit = match metric.unit() {
            "1" => String::new(),
            u => format!(" {u}"),
        };
        if k > 1 {
            let (l, y) = (Summary::of(&l), Summary::of(&y));
            let ((ml, sl), (my, sy)) = ((l.mean, l.se()), (y.mean, y.se()));
            let _ = writeln!(
                out,
                "# {}: LIGGGHTS {} ± {}, YADE {} ± {}{unit} (mean ± standard error)",
                metric.about(),
                num(ml),
                num(sl),
                num(my),
                num(sy)
            );
            let rule = if metric == Metric::FinalKineticEnergy {
                "{ scale = \"log\" }"
            } else {
                "{}"
            };
            let _ = writeln!(out, "{name} = {rule}");
        } else {
            let (l, y) = (l[0], y[0]);
            let spread = (l - y).abs();
            let floor = 0.01 * 0.5 * (l.abs() + y.abs());
            let _ = writeln!(
                out,
                "# {}: LIGGGHTS {}, YADE {}{unit}; tolerance max(floor, 3 x {}):\n# the floor is 1 % of their mean (tighten it to what the physics guarantees).",
                metric.about(),
                num(l),
                num(y),
                num(spread)
            );
            let theory = match metric {
                Metric::RestitutionPair | Metric::RestitutionWall => {
                    let restitution = if metric == Metric::RestitutionPair {
                        pair_restitution
                    } else {
                        wall_restitution
                    };
                    let _ = writeln!(out, "# Theory: the input restitution {restitution} ± 1 %.");
                    format!(
                        ", theory = [{}, {}]",
                        num(restitution * 0.99),
                        num(restitution * 1.01)
                    )
                }
                _ => String::new(),
            };
            let _ = writeln!(
                out,
                "{name} = {{ floor = {}, factor = 3.0{theory} }}",
                num(floor.max(f64::MIN_POSITIVE))
            );
        }
        proposed += 1;
    }
    if proposed == 0 {
        return Err(Error::Input(InputError::new(
            case_dir,
            Location::File,
            "no metric can be computed from both stored references".to_string(),
            "check the scenario tracks spheres (output.trajectory_ids) or holds a bed of at least 50 spheres",
        )));
    }
    Ok(out)
}
