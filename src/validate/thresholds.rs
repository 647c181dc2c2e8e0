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

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct ThresholdsSpec {
    cases: BTreeMap<String, CaseSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct CaseSpec {
    sampling_box_min_m: Option<[f64; 3]>,
    sampling_box_max_m: Option<[f64; 3]>,
    /// Thickness of the φ(z) slabs.
    slab_m: Option<f64>,
    metrics: BTreeMap<String, RuleSpec>,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RuleSpec {
    floor: f64,
    factor: f64,
    theory: Option<[f64; 2]>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rule {
    pub floor: f64,
    pub factor: f64,
    pub theory: Option<(f64, f64)>,
}

impl Rule {
    pub fn tolerance(&self, spread: f64) -> f64 {
        self.floor.max(self.factor * spread)
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct CaseThresholds {
    pub sampling_box: Option<(Vec3, Vec3)>,
    pub slab_m: f64,
    /// In the file's order (sorted by name).
    pub metrics: Vec<(Metric, Rule)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Thresholds {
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
                if !(r.floor >= 0.0
                    && r.factor >= 0.0
                    && r.floor.is_finite()
                    && r.factor.is_finite())
                {
                    return Err(bad(
                        key,
                        "floor and factor must be finite and >= 0".into(),
                        "give non-negative numbers",
                    ));
                }
                metrics.push((
                    metric,
                    Rule {
                        floor: r.floor,
                        factor: r.factor,
                        theory: r.theory.map(|[lo, hi]| (lo, hi)),
                    },
                ));
            }
            cases.insert(
                case,
                CaseThresholds {
                    sampling_box,
                    slab_m: c.slab_m.unwrap_or(0.004),
                    metrics,
                },
            );
        }
        Ok(Thresholds { cases })
    }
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
            e.contains("thresholds.toml:2:") && e.contains("factor"),
            "{e}"
        );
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
