//! `reference/thresholds.toml`: per case, the sampling box of the bed
//! metrics and, per metric, the tolerance rule of DESIGN.md: talus's value t
//! passes against YADE's y and LIGGGHTS' l when |t − y| and |t − l| are each
//! within max(floor, factor × |y − l|), and, when a theory band is given, t
//! lies in it.

use std::collections::BTreeMap;
use std::path::Path;

use serde::Deserialize;

use crate::error::{Error, InputError, Location, Result};
use crate::physics::Vec3;

use super::case_metrics::Metric;
use crate::scenario::realization::MAX_REALIZATIONS;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdsSpec {
    /// The chance that a correct engine fails one validate run of the
    /// ensemble metrics, all together.
    false_alarm_rate: Option<f64>,
    cases: BTreeMap<String, CaseSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseSpec {
    /// Independent runs per code (see `scenario::realization`); 1 for a
    /// deterministic case.
    realizations: Option<u32>,
    /// Realizations stored per code, when fewer than `realizations` (a
    /// reference code too slow to run all of them here).
    stored_realizations: Option<StoredSpec>,
    sampling_box_min_m: Option<[f64; 3]>,
    sampling_box_max_m: Option<[f64; 3]>,
    /// Thickness of the φ(z) slabs.
    slab_m: Option<f64>,
    metrics: BTreeMap<String, RuleSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct StoredSpec {
    yade: Option<u32>,
    liggghts: Option<u32>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RuleSpec {
    floor: Option<f64>,
    factor: Option<f64>,
    theory: Option<[f64; 2]>,
    margin: Option<f64>,
    scale: Option<Scale>,
}

/// Where an ensemble metric's means are compared.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    Linear,
    /// ln of the value: for a quantity that spans decades between
    /// realizations (the residual kinetic energy of a settled bed).
    Log,
}

/// How one metric is judged.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Rule {
    /// A deterministic case (one realization per code): talus's value t
    /// passes when |t − y| and |t − l| are each within
    /// max(floor, factor × |y − l|), and t lies in the theory band if one is
    /// given.
    Single {
        floor: f64,
        factor: f64,
        theory: Option<(f64, f64)>,
    },
    /// An ensemble case: talus's mean must lie in the envelope of the two
    /// reference means, widened by `margin` (in the metric's units, or in
    /// ln units on the log scale), beyond which only chance may take it
    /// (`super::statistics`); the theory band, if given, holds talus's mean.
    Ensemble {
        margin: f64,
        scale: Scale,
        theory: Option<(f64, f64)>,
    },
}

/// The suite's false-alarm rate when thresholds.toml states none.
pub const DEFAULT_FALSE_ALARM_RATE: f64 = 0.01;

#[derive(Debug, Clone, PartialEq)]
pub struct CaseThresholds {
    /// Talus's realizations, and the most any code stores.
    pub realizations: u32,
    /// The realizations 0..k each code stores.
    pub stored_yade: u32,
    pub stored_liggghts: u32,
    pub sampling_box: Option<(Vec3, Vec3)>,
    pub slab_m: f64,
    /// In the file's order (sorted by name).
    pub metrics: Vec<(Metric, Rule)>,
}

impl CaseThresholds {
    pub fn is_ensemble(&self) -> bool {
        self.realizations > 1
    }

    /// The realizations `code` stores.
    pub fn stored(&self, code: crate::refcodes::Code) -> u32 {
        match code {
            crate::refcodes::Code::Yade => self.stored_yade,
            crate::refcodes::Code::Liggghts => self.stored_liggghts,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
    pub false_alarm_rate: f64,
    pub cases: BTreeMap<String, CaseThresholds>,
}

impl Thresholds {
    pub fn load(path: &Path) -> Result<Thresholds> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        let spec: ThresholdsSpec = toml::from_str(&text).map_err(|e| {
            Error::Input(crate::error::toml_error(
                path,
                &text,
                &e,
                "see the header of reference/thresholds.toml for the format",
            ))
        })?;
        let bad = |key: String, message: String, fix: &str| {
            Error::Input(InputError::new(path, Location::Key(key), message, fix))
        };
        let mut cases = BTreeMap::new();
        for (case, c) in spec.cases {
            let sampling_box = match (c.sampling_box_min_m, c.sampling_box_max_m) {
                (Some(lo), Some(hi)) => {
                    if (0..3).any(|a| lo[a] >= hi[a]) {
                        return Err(bad(
                            format!("cases.{case}.sampling_box_min_m"),
                            "the minimum corner is not below the maximum corner".into(),
                            "give min < max on every axis",
                        ));
                    }
                    Some((Vec3::from(lo), Vec3::from(hi)))
                }
                (None, None) => None,
                _ => {
                    return Err(bad(
                        format!("cases.{case}.sampling_box_min_m"),
                        "a sampling box needs both corners".into(),
                        "give sampling_box_min_m and sampling_box_max_m",
                    ))
                }
            };
            let realizations = c.realizations.unwrap_or(1);
            if !(1..=MAX_REALIZATIONS).contains(&realizations) || realizations == 2 {
                return Err(bad(
                    format!("cases.{case}.realizations"),
                    format!("{realizations} realizations: a case has 1 (deterministic) or 3 to {MAX_REALIZATIONS} (an ensemble, whose spread needs at least 3)"),
                    "give 1, or e.g. 16",
                ));
            }
            let stored = |count: Option<u32>, code: &str| match count {
                None => Ok(realizations),
                Some(k) if (1..=realizations).contains(&k) => Ok(k),
                Some(k) => Err(bad(
                    format!("cases.{case}.stored_realizations.{code}"),
                    format!("{k} stored realizations, of the case's {realizations}"),
                    "give from 1 to the case's realizations",
                )),
            };
            let spec = c.stored_realizations.as_ref();
            let stored_yade = stored(spec.and_then(|s| s.yade), "yade")?;
            let stored_liggghts = stored(spec.and_then(|s| s.liggghts), "liggghts")?;
            let mut metrics = Vec::new();
            for (name, r) in c.metrics {
                let key = format!("cases.{case}.metrics.{name}");
                let metric = Metric::from_name(&name).ok_or_else(|| {
                    bad(
                        key.clone(),
                        format!("no metric named `{name}`"),
                        &format!("use one of: {}", Metric::names().join(", ")),
                    )
                })?;
                if metric.needs_sampling_box() && sampling_box.is_none() {
                    return Err(bad(
                        key,
                        format!(
                            "`{name}` is measured in the sampling box, and case `{case}` has none"
                        ),
                        "add sampling_box_min_m and sampling_box_max_m to the case",
                    ));
                }
                let rule = rule(realizations, &r)
                    .map_err(|(message, fix)| bad(key.clone(), message, fix))?;
                metrics.push((metric, rule));
            }
            cases.insert(
                case,
                CaseThresholds {
                    realizations,
                    stored_yade,
                    stored_liggghts,
                    sampling_box,
                    slab_m: c.slab_m.unwrap_or(0.004),
                    metrics,
                },
            );
        }
        let false_alarm_rate = spec.false_alarm_rate.unwrap_or(DEFAULT_FALSE_ALARM_RATE);
        if !(false_alarm_rate > 0.0 && false_alarm_rate < 0.5) {
            return Err(bad(
                "false_alarm_rate".into(),
                format!("{false_alarm_rate} is not a probability in (0, 0.5)"),
                "give e.g. 0.01",
            ));
        }
        Ok(Thresholds {
            false_alarm_rate,
            cases,
        })
    }
}

/// A metric's rule from its table, by the case's kind: floor and factor for
/// one realization; margin and scale for an ensemble.
fn rule(realizations: u32, r: &RuleSpec) -> std::result::Result<Rule, (String, &'static str)> {
    let theory = match r.theory {
        Some([lo, hi]) if !(lo.is_finite() && hi.is_finite() && lo <= hi) => {
            return Err((
                format!("theory = [{lo}, {hi}] is not a band lo <= hi"),
                "give two finite numbers, the lower first",
            ))
        }
        t => t.map(|[lo, hi]| (lo, hi)),
    };
    if realizations == 1 {
        if r.margin.is_some() || r.scale.is_some() {
            return Err((
                "margin and scale judge an ensemble, and this case has one realization".into(),
                "give floor and factor, or declare the case's realizations",
            ));
        }
        let (Some(floor), Some(factor)) = (r.floor, r.factor) else {
            return Err((
                "a case of one realization needs floor and factor".into(),
                "give e.g. { floor = 1e-3, factor = 3.0 }",
            ));
        };
        if !(floor >= 0.0 && factor >= 0.0 && floor.is_finite() && factor.is_finite()) {
            return Err((
                "floor and factor must be finite and >= 0".into(),
                "give non-negative numbers",
            ));
        }
        return Ok(Rule::Single {
            floor,
            factor,
            theory,
        });
    }
    if r.floor.is_some() || r.factor.is_some() {
        return Err((
            "floor and factor judge one realization, and this case is an ensemble".into(),
            "remove them: an ensemble metric is judged by its statistics, widened by an optional margin",
        ));
    }
    let margin = r.margin.unwrap_or(0.0);
    if !(margin >= 0.0 && margin.is_finite()) {
        return Err((
            format!("margin = {margin} must be finite and >= 0"),
            "give a non-negative margin in the metric's units",
        ));
    }
    Ok(Rule::Ensemble {
        margin,
        scale: r.scale.unwrap_or(Scale::Linear),
        theory,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal(text: &str) -> String {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("thresholds.toml");
        std::fs::write(&path, text).unwrap();
        Thresholds::load(&path).unwrap_err().to_string()
    }

    #[test]
    fn bad_thresholds_are_refused_naming_the_key() {
        let e = refusal("[cases.a.metrics]\nphi = { floor = 0.1, factor = 3.0 }\n");
        assert!(
            e.contains("cases.a.metrics.phi") && e.contains("phi_central"),
            "{e}"
        );
        let e = refusal("[cases.a.metrics]\noverlap_mean_rel = { floor = 0.1, factor = 3.0 }\n");
        assert!(e.contains("sampling box"), "{e}");
        let e = refusal("[cases.a.metrics]\nenergy_drift = { floor = -1.0, factor = 3.0 }\n");
        assert!(
            e.contains("cases.a.metrics.energy_drift") && e.contains(">= 0"),
            "{e}"
        );
        let e = refusal("[cases.a.metrics]\nenergy_drift = { floor = 1.0 }\n");
        assert!(
            e.contains("cases.a.metrics.energy_drift") && e.contains("floor and factor"),
            "{e}"
        );
        let e = refusal("[cases.a.metrics]\nenergy_drift = { flor = 1.0 }\n");
        assert!(
            e.contains("thresholds.toml:2:") && e.contains("flor"),
            "{e}"
        );
    }

    #[test]
    fn ensemble_rules_are_refused_where_they_do_not_apply() {
        // An ensemble of 2 has no spread worth the name.
        let e = refusal("[cases.a]\nrealizations = 2\n[cases.a.metrics]\nenergy_drift = {}\n");
        assert!(e.contains("cases.a.realizations"), "{e}");
        // A tolerance rule on an ensemble, a margin on one run.
        let e = refusal("[cases.a]\nrealizations = 8\n[cases.a.metrics]\nenergy_drift = { floor = 1.0, factor = 3.0 }\n");
        assert!(
            e.contains("ensemble") && e.contains("floor and factor"),
            "{e}"
        );
        let e = refusal("[cases.a.metrics]\nenergy_drift = { margin = 1.0 }\n");
        assert!(e.contains("one realization"), "{e}");
        let e = refusal(
            "[cases.a]\nrealizations = 8\n[cases.a.metrics]\nenergy_drift = { margin = -1.0 }\n",
        );
        assert!(e.contains(">= 0"), "{e}");
        let e = refusal("[cases.a]\nrealizations = 8\nstored_realizations = { yade = 9 }\n[cases.a.metrics]\nenergy_drift = {}\n");
        assert!(e.contains("cases.a.stored_realizations.yade"), "{e}");
        let e = refusal("false_alarm_rate = 0.7\n[cases.a.metrics]\nenergy_drift = { floor = 1.0, factor = 3.0 }\n");
        assert!(e.contains("false_alarm_rate"), "{e}");
        let e = refusal("[cases.a]\nrealizations = 8\n[cases.a.metrics]\nenergy_drift = { theory = [2.0, 1.0] }\n");
        assert!(e.contains("theory"), "{e}");
    }

    #[test]
    fn the_stored_thresholds_load() {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/thresholds.toml");
        let t = Thresholds::load(&path).unwrap();
        for case in super::super::Suite::Full.cases() {
            assert!(t.cases.contains_key(*case), "{case}");
        }
    }
}
