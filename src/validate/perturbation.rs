//! Deliberate changes of talus's physics (never the references'), to see
//! the gate fail and to measure its power (`talus sensitivity`).
//!
//! `--perturb KEY=VALUE` sets a property, `--perturb KEY*=FACTOR` scales
//! it: `friction`, `restitution` and `youngs_modulus` of every material
//! (particles and walls), `dt_s` of the run (the steps, sample intervals
//! and event steps follow, as if the scenario had said it).

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Property {
    Friction,
    Restitution,
    YoungsModulus,
    TimeStep,
}

impl Property {
    pub const ALL: [Property; 4] = [
        Property::Friction,
        Property::Restitution,
        Property::YoungsModulus,
        Property::TimeStep,
    ];

    pub fn key(self) -> &'static str {
        match self {
            Property::Friction => "friction",
            Property::Restitution => "restitution",
            Property::YoungsModulus => "youngs_modulus",
            Property::TimeStep => "dt_s",
        }
    }

    /// The scenario key it edits, in every `[materials.*]` table or in
    /// `[run]`.
    fn toml_key(self) -> &'static str {
        match self {
            Property::Friction => "friction",
            Property::Restitution => "restitution",
            Property::YoungsModulus => "youngs_modulus_pa",
            Property::TimeStep => "dt_s",
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Change {
    Set(f64),
    Scale(f64),
}

#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Perturbation {
    pub property: Property,
    pub change: Change,
}

impl std::fmt::Display for Perturbation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.change {
            Change::Set(v) => write!(f, "{}={v}", self.property.key()),
            Change::Scale(v) => write!(f, "{}*={v}", self.property.key()),
        }
    }
}

const FIX: &str =
    "write e.g. friction=0.4 or friction*=0.8 (keys: friction, restitution, youngs_modulus, dt_s)";

impl std::str::FromStr for Perturbation {
    type Err = String;
    fn from_str(s: &str) -> std::result::Result<Self, String> {
        let (key, value, scale) = match s.split_once("*=") {
            Some((k, v)) => (k, v, true),
            None => {
                let (k, v) = s.split_once('=').ok_or(format!(
                    "`{s}` is not KEY=VALUE or KEY*=FACTOR (fix: {FIX})"
                ))?;
                (k, v, false)
            }
        };
        let property = Property::ALL
            .into_iter()
            .find(|p| p.key() == key.trim())
            .ok_or(format!("unknown key `{key}` (fix: {FIX})"))?;
        let v: f64 = value
            .trim()
            .parse()
            .map_err(|_| format!("`{value}` is not a number (fix: {FIX})"))?;
        if !v.is_finite() || v < 0.0 || (v == 0.0 && (scale || property != Property::Friction)) {
            return Err(format!(
                "`{value}` must be a finite number > 0 (>= 0 for a friction coefficient) (fix: {FIX})"
            ));
        }
        Ok(Perturbation {
            property,
            change: if scale {
                Change::Scale(v)
            } else {
                Change::Set(v)
            },
        })
    }
}

impl Perturbation {
    /// Edits a scenario's TOML (`Scenario::load_edited` checks the result
    /// by the scenario's own rules, e.g. restitution in [0, 1]).
    pub fn edit(&self, table: &mut toml::Table) -> Result<(), String> {
        let key = self.property.toml_key();
        let apply = |t: &mut toml::Table, context: &str| -> Result<(), String> {
            let old = match t.get(key) {
                Some(toml::Value::Float(v)) => *v,
                Some(toml::Value::Integer(v)) => *v as f64,
                _ => return Err(format!("{context} has no number `{key}` to perturb")),
            };
            let new = match self.change {
                Change::Set(v) => v,
                Change::Scale(f) => old * f,
            };
            t.insert(key.to_string(), toml::Value::Float(new));
            Ok(())
        };
        match self.property {
            Property::TimeStep => match table.get_mut("run") {
                Some(toml::Value::Table(run)) => apply(run, "[run]"),
                _ => Err("the scenario has no [run] table".into()),
            },
            _ => {
                match table.get_mut("materials") {
                    Some(toml::Value::Table(materials)) => {
                        for (name, m) in materials.iter_mut() {
                            match m {
                                toml::Value::Table(m) => apply(m, &format!("[materials.{name}]"))?,
                                _ => return Err(format!("materials.{name} is not a table")),
                            }
                        }
                    }
                    _ => return Err("the scenario has no [materials] tables".into()),
                }
                // The pair entries set restitution and friction of the
                // contacts they name: perturbed alike, or a mixture's
                // unlike contacts would keep their values. (Young's
                // modulus lives in the materials only.)
                if self.property != Property::YoungsModulus {
                    if let Some(toml::Value::Array(pairs)) = table.get_mut("material_pairs") {
                        for (k, pair) in pairs.iter_mut().enumerate() {
                            match pair {
                                toml::Value::Table(p) => {
                                    apply(p, &format!("[[material_pairs]] {k}"))?
                                }
                                _ => return Err(format!("material_pairs[{k}] is not a table")),
                            }
                        }
                    }
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perturbations_parse_and_refuse_with_the_fix() {
        let p: Perturbation = "friction=0.4".parse().unwrap();
        assert_eq!(p.change, Change::Set(0.4));
        let p: Perturbation = "youngs_modulus*=2".parse().unwrap();
        assert_eq!(
            (p.property, p.change),
            (Property::YoungsModulus, Change::Scale(2.0))
        );
        assert_eq!(p.to_string(), "youngs_modulus*=2");
        for bad in [
            "friction",
            "mass=2",
            "dt_s*=-1",
            "friction=NaN",
            "restitution=0",
            "friction*=0",
        ] {
            let e = bad.parse::<Perturbation>().unwrap_err();
            assert!(e.contains("fix:"), "{bad}: {e}");
        }
        assert!("friction=0".parse::<Perturbation>().is_ok());
    }

    #[test]
    fn restitution_and_friction_reach_the_pair_entries_too() {
        let mut t: toml::Table = toml::from_str(
            "[materials.a]\nrestitution = 0.5\nfriction = 0.5\nyoungs_modulus_pa = 5e6\n[[material_pairs]]\nmaterials = [\"a\", \"b\"]\nrestitution = 0.6\nfriction = 0.25\n",
        )
        .unwrap();
        for p in ["restitution*=0.5", "friction*=2", "youngs_modulus*=2"] {
            p.parse::<Perturbation>().unwrap().edit(&mut t).unwrap();
        }
        let pair = &t["material_pairs"].as_array().unwrap()[0];
        assert_eq!(pair["restitution"].as_float(), Some(0.3));
        assert_eq!(pair["friction"].as_float(), Some(0.5));
        assert_eq!(
            t["materials"]["a"]["youngs_modulus_pa"].as_float(),
            Some(1e7)
        );
        assert!(pair.get("youngs_modulus_pa").is_none());
    }

    #[test]
    fn an_edit_reaches_every_material_and_the_run() {
        let mut t: toml::Table = toml::from_str(
            "[materials.a]\nfriction = 0.5\nyoungs_modulus_pa = 5e6\n[materials.b]\nfriction = 0.3\nyoungs_modulus_pa = 1e7\n[run]\ndt_s = 2e-5\n",
        )
        .unwrap();
        "youngs_modulus*=2"
            .parse::<Perturbation>()
            .unwrap()
            .edit(&mut t)
            .unwrap();
        "dt_s*=2"
            .parse::<Perturbation>()
            .unwrap()
            .edit(&mut t)
            .unwrap();
        "friction=0.1"
            .parse::<Perturbation>()
            .unwrap()
            .edit(&mut t)
            .unwrap();
        assert_eq!(
            t["materials"]["a"]["youngs_modulus_pa"].as_float(),
            Some(1e7)
        );
        assert_eq!(
            t["materials"]["b"]["youngs_modulus_pa"].as_float(),
            Some(2e7)
        );
        assert_eq!(t["materials"]["b"]["friction"].as_float(), Some(0.1));
        assert_eq!(t["run"]["dt_s"].as_float(), Some(4e-5));
        let e = "restitution=0.5"
            .parse::<Perturbation>()
            .unwrap()
            .edit(&mut t)
            .unwrap_err();
        assert!(e.contains("restitution"), "{e}");
    }
}
