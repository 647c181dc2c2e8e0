//! The scenario file as written by users: TOML, SI units, every key named
//! with its unit. These types only mirror the file (serde, unknown keys
//! refused); `scenario::validate` turns them into a checked `Scenario`.

use std::collections::BTreeMap;

use serde::de::{self, Deserializer, Visitor};
use serde::Deserialize;

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScenarioSpec {
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Gravitational acceleration, m/s².
    pub gravity_m_s2: [f64; 3],
    pub domain: DomainSpec,
    pub materials: BTreeMap<String, MaterialSpec>,
    /// One group (`[particles]`) or several (`[[particles]]`), their spheres
    /// numbered in the order written.
    pub particles: ParticleGroups,
    /// Restitution and friction of contacts between two different particle
    /// materials (and, when one names a wall's material, of that wall's
    /// contacts with the other).
    #[serde(default)]
    pub material_pairs: Vec<MaterialPairSpec>,
    #[serde(default)]
    pub walls: Vec<WallSpec>,
    #[serde(default)]
    pub events: Vec<EventSpec>,
    pub discharge: Option<DischargeSpec>,
    pub run: RunSpec,
    pub output: OutputSpec,
}

/// The simulated box. Spheres that leave it are removed (and counted as lost).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DomainSpec {
    pub min_m: [f64; 3],
    pub max_m: [f64; 3],
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    pub density_kg_m3: f64,
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    /// Coefficient of normal restitution of contacts involving this material
    /// (for walls: of sphere–wall contacts).
    pub restitution: f64,
    /// Coulomb friction coefficient, as above.
    pub friction: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialPairSpec {
    /// The two materials' names.
    pub materials: [String; 2],
    pub restitution: f64,
    pub friction: f64,
}

/// The particle groups: `[particles]` is one, `[[particles]]` a list.
#[derive(Debug, Clone)]
pub struct ParticleGroups(pub Vec<ParticlesSpec>);

impl<'de> Deserialize<'de> for ParticleGroups {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct GroupsVisitor;
        impl<'de> Visitor<'de> for GroupsVisitor {
            type Value = ParticleGroups;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a [particles] table or a list of [[particles]] tables")
            }
            fn visit_map<A: de::MapAccess<'de>>(self, map: A) -> Result<Self::Value, A::Error> {
                let one = ParticlesSpec::deserialize(de::value::MapAccessDeserializer::new(map))?;
                Ok(ParticleGroups(vec![one]))
            }
            fn visit_seq<A: de::SeqAccess<'de>>(self, seq: A) -> Result<Self::Value, A::Error> {
                let many =
                    Vec::<ParticlesSpec>::deserialize(de::value::SeqAccessDeserializer::new(seq))?;
                Ok(ParticleGroups(many))
            }
        }
        deserializer.deserialize_any(GroupsVisitor)
    }
}

/// One group of spheres: either `file` (a sphere CSV) or `count` +
/// `distribution` + `insertion`, of one material (or, for a file with a
/// `material` column, of the materials its rows name).
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ParticlesSpec {
    /// The group's material; for a sphere file with a `material` column, the
    /// material of rows that leave it empty (optional there).
    pub material: Option<String>,
    /// Sphere CSV, relative to the scenario file.
    pub file: Option<String>,
    pub count: Option<usize>,
    pub seed: Option<u64>,
    pub distribution: Option<DistributionSpec>,
    pub insertion: Option<InsertionSpec>,
    /// Largest overlap accepted between spheres of `file`, as a fraction
    /// of the smaller radius (default 0.05).
    pub max_initial_overlap: Option<f64>,
}

/// Radius distributions (by number unless said otherwise).
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum DistributionSpec {
    Uniform {
        min_m: f64,
        max_m: f64,
    },
    Lognormal {
        median_m: f64,
        /// Standard deviation of ln(r).
        sigma: f64,
        min_m: f64,
        max_m: f64,
    },
    Discrete {
        radii_m: Vec<f64>,
        weights: Vec<f64>,
        by: WeightBasis,
    },
}

#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WeightBasis {
    Count,
    Mass,
}

/// Random sequential addition: whole spheres inside the region, no two closer
/// than `min_gap_m`.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct InsertionSpec {
    pub region_min_m: [f64; 3],
    pub region_max_m: [f64; 3],
    #[serde(default)]
    pub min_gap_m: f64,
    /// Initial speed of every sphere in a random direction, m/s.
    #[serde(default)]
    pub initial_speed_m_s: f64,
    /// Placement attempts per sphere before giving up.
    #[serde(default = "default_max_attempts")]
    pub max_attempts: u32,
}

fn default_max_attempts() -> u32 {
    100_000
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WallSpec {
    /// Referred to by events; unique.
    pub name: String,
    /// Defaults to the particles' material.
    pub material: Option<String>,
    #[serde(default = "yes")]
    pub enabled: bool,
    pub shape: ShapeSpec,
}

fn yes() -> bool {
    true
}

#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ShapeSpec {
    /// A half-space: spheres keep to the side the normal points to. With a
    /// `hole` it is a thin plate instead (both sides solid), so spheres can
    /// fall through the hole; holed planes must be horizontal.
    Plane {
        point_m: [f64; 3],
        normal: [f64; 3],
        hole: Option<HoleSpec>,
    },
    /// The inside of an axis-aligned box: six half-spaces, less `open_faces`
    /// (any of "-x", "+x", "-y", "+y", "-z", "+z").
    Box {
        min_m: [f64; 3],
        max_m: [f64; 3],
        #[serde(default)]
        open_faces: Vec<String>,
    },
    /// Lateral surface of a vertical cylinder between two heights.
    Cylinder {
        center_xy_m: [f64; 2],
        radius_m: f64,
        z_min_m: f64,
        z_max_m: f64,
    },
    /// Lateral surface of a vertical cone frustum (a hopper).
    Cone {
        center_xy_m: [f64; 2],
        z_bottom_m: f64,
        radius_bottom_m: f64,
        z_top_m: f64,
        radius_top_m: f64,
    },
}

/// A hole centred on the plane's `point_m`.
#[derive(Debug, Clone, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum HoleSpec {
    Circle { radius_m: f64 },
    Rectangle { size_x_m: f64, size_y_m: f64 },
}

/// Switch a wall on or off at a time.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EventSpec {
    pub t_s: f64,
    pub wall: String,
    pub enabled: bool,
}

/// Discharge accounting: mass whose centre is below `count_below_z_m` (plus
/// removed spheres) is discharged; spheres below `remove_below_z_m` are removed.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DischargeSpec {
    pub count_below_z_m: f64,
    pub remove_below_z_m: f64,
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    pub dt_s: TimeStepSpec,
    /// Used by `dt_s = "auto"`: dt = this fraction of the Rayleigh time.
    #[serde(default = "default_rayleigh_fraction")]
    pub rayleigh_fraction: f64,
    pub duration_s: f64,
    pub model: ModelSpec,
    #[serde(default)]
    pub grid: GridKind,
    /// Tangential-history slots per sphere (contacts at once).
    #[serde(default = "default_max_contacts")]
    pub max_contacts_per_particle: usize,
    /// Verlet-list skin (m); default `DEFAULT_SKIN_PER_MAX_RADIUS` × the
    /// largest radius. 0 rebuilds the neighbour list every step.
    pub neighbour_skin_m: Option<f64>,
    /// A speed above this stops the run (exit 3); default: half the
    /// smallest radius per step, where contacts can no longer be resolved.
    pub max_speed_m_s: Option<f64>,
    /// An overlap above this fraction of the smaller radius stops the run
    /// (exit 3); default 0.5.
    pub max_overlap_per_radius: Option<f64>,
}

fn default_rayleigh_fraction() -> f64 {
    0.1
}

fn default_max_contacts() -> usize {
    24
}

/// `dt_s = 2e-5` or `dt_s = "auto"`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum TimeStepSpec {
    Seconds(f64),
    Auto,
}

impl<'de> Deserialize<'de> for TimeStepSpec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct TimeStepVisitor;
        impl Visitor<'_> for TimeStepVisitor {
            type Value = TimeStepSpec;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a time step in seconds or the string \"auto\"")
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<TimeStepSpec, E> {
                Ok(TimeStepSpec::Seconds(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<TimeStepSpec, E> {
                Ok(TimeStepSpec::Seconds(v as f64))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<TimeStepSpec, E> {
                if v == "auto" {
                    Ok(TimeStepSpec::Auto)
                } else {
                    Err(E::invalid_value(de::Unexpected::Str(v), &self))
                }
            }
        }
        deserializer.deserialize_any(TimeStepVisitor)
    }
}

#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum ModelSpec {
    HertzMindlin {
        #[serde(default)]
        tangential: TangentialSpec,
    },
    Hooke {
        /// LIGGGHTS' `characteristicVelocity`: sets the Hooke stiffness so a
        /// contact at this speed overlaps as much as a Hertz one would.
        characteristic_velocity_m_s: f64,
        #[serde(default)]
        tangential: TangentialSpec,
    },
    Relaxation {
        #[serde(default = "default_relaxation_iterations")]
        iterations: u32,
        #[serde(default = "default_relaxation_factor")]
        relaxation_factor: f64,
    },
}

/// `run.model.tangential`: how friction bounds the tangential force
/// (physics::tangential_history::TangentialLaw).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TangentialSpec {
    #[default]
    Liggghts,
    Coulomb,
}

impl From<TangentialSpec> for crate::physics::tangential_history::TangentialLaw {
    fn from(spec: TangentialSpec) -> Self {
        match spec {
            TangentialSpec::Liggghts => Self::Liggghts,
            TangentialSpec::Coulomb => Self::Coulomb,
        }
    }
}

fn default_relaxation_iterations() -> u32 {
    8
}

/// Jacobi iterations over-correct when a sphere has several overlaps at once;
/// half the projection per iteration converges without oscillation.
fn default_relaxation_factor() -> f64 {
    0.5
}

#[derive(
    Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize, clap::ValueEnum,
)]
#[serde(rename_all = "kebab-case")]
pub enum GridKind {
    /// The seed paper's per-cell linked lists.
    #[default]
    LinkedList,
    /// Counting sort of particles by cell.
    Sorted,
}

impl GridKind {
    pub fn name(self) -> &'static str {
        match self {
            GridKind::LinkedList => "linked-list",
            GridKind::Sorted => "sorted",
        }
    }
}

#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// Interval of the rows of series.csv; a whole number of time steps.
    pub sample_interval_s: f64,
    /// Times of extra snapshots (the final state is always written).
    #[serde(default)]
    pub snapshot_times_s: Vec<f64>,
    /// Spheres whose state is written at every sample to trajectories.csv.
    #[serde(default)]
    pub trajectory_ids: Vec<usize>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::tangential_history::TangentialLaw;

    /// Each tangential law's name (in messages: an export's refusal names
    /// the law the scenario asked for) is the spelling a scenario gives it:
    /// parsed back, it is the same law (cargo-mutants: a name of "" or
    /// "xyzzy" passed every test).
    #[test]
    fn each_tangential_law_is_named_as_a_scenario_spells_it() {
        #[derive(Deserialize)]
        struct Key {
            tangential: TangentialSpec,
        }
        for law in [TangentialLaw::Liggghts, TangentialLaw::Coulomb] {
            let key: Key = toml::from_str(&format!("tangential = \"{}\"", law.name())).unwrap();
            assert_eq!(TangentialLaw::from(key.tangential), law);
        }
    }
}
