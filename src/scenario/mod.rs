//! Scenarios: the TOML file (`spec`), its validation into a `Scenario` with
//! SI values, and the setup of the initial spheres (from a sphere file, or a
//! seeded size distribution and random sequential addition).

pub mod cells;
pub mod distribution;
pub mod insertion;
pub mod names;
pub mod realization;
pub mod spec;
mod validate;

use validate::Validator;

use std::path::{Path, PathBuf};

use crate::error::{InputError, Location};
use crate::physics::law::ContactLaw;
use crate::physics::material::{Material, PairMaterial};
use crate::physics::sphere::Sphere;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;
pub use spec::GridKind;
use spec::*;

/// Wall surfaces a scenario may have: the CPU engine keeps one bit per
/// surface and sphere for "this wall spring is live" (a u64).
pub const MAX_WALL_SURFACES: usize = 64;

/// A checked scenario: every value finite and in range, spheres set up.
#[derive(Debug, Clone)]
pub struct Scenario {
    pub name: String,
    pub description: String,
    pub path: PathBuf,
    /// SHA-256 of the scenario file's bytes.
    pub file_sha256: String,
    pub gravity_m_s2: Vec3,
    pub domain: Domain,
    /// The spheres' materials, in the order the particle groups first use
    /// them (at most `MAX_PARTICLE_MATERIALS`).
    pub particle_materials: Vec<Material>,
    /// Each sphere's index into `particle_materials`, by id.
    pub sphere_materials: Vec<u8>,
    /// The effective properties of a sphere–sphere contact between
    /// materials a and b at [a * n + b] (n = `particle_materials.len()`),
    /// derived once here for every engine, exporter and report.
    pub sphere_pairs: Vec<PairMaterial>,
    /// The initial spheres; their index is their id.
    pub spheres: Vec<Sphere>,
    /// Wall primitives (a box contributes one per closed face).
    pub walls: Vec<Wall>,
    /// Sorted by step.
    pub events: Vec<WallEvent>,
    pub discharge: Option<Discharge>,
    pub run: RunSettings,
    pub output: OutputSettings,
    pub rayleigh_time_s: f64,
    /// The realization loaded (`LoadOptions::realization`); 0 is the
    /// scenario as written.
    pub realization: u32,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Domain {
    pub min_m: Vec3,
    pub max_m: Vec3,
}

impl Domain {
    pub fn contains(&self, x: &Vec3) -> bool {
        (0..3).all(|a| x[a] >= self.min_m[a] && x[a] <= self.max_m[a])
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Wall {
    /// The scenario's wall name (shared by a box's faces).
    pub name: String,
    pub geometry: WallGeometry,
    pub material: Material,
    /// The effective properties of a sphere's contact with this wall, per
    /// particle material (the wall's restitution and friction govern it,
    /// unless a `[[material_pairs]]` entry names the two).
    pub pairs: Vec<PairMaterial>,
    pub enabled: bool,
}

/// Switches every primitive of one named wall at the start of `step`.
#[derive(Debug, Clone, PartialEq)]
pub struct WallEvent {
    pub step: u64,
    pub wall_name: String,
    pub wall_indices: Vec<usize>,
    pub enabled: bool,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Discharge {
    pub count_below_z_m: f64,
    pub remove_below_z_m: f64,
}

/// How a sphere leaves a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Escape {
    /// Below the removal plane: removed and counted as discharged.
    Discharged,
    /// Out of the domain another way: removed and counted as lost.
    Lost,
}

/// Whether a sphere centred at `x` leaves the run, and how. The one rule for
/// every engine and for the reference codes' dumps. A non-finite position
/// is not an escape: the sphere stays, so that the numerical-safety check
/// (engine::safety) stops the run on it instead of counting it as lost.
pub fn escape(domain: &Domain, discharge: Option<Discharge>, x: &Vec3) -> Option<Escape> {
    if !x.iter().all(|c| c.is_finite()) {
        None
    } else if discharge.is_some_and(|d| x.z < d.remove_below_z_m) {
        Some(Escape::Discharged)
    } else if !domain.contains(x) {
        Some(Escape::Lost)
    } else {
        None
    }
}

/// The box of positions from which no sphere escapes: the domain above
/// the removal plane, as (lowest, highest) corner. `escape` is `None` for
/// every position inside it (bounds included); one outside may be on the
/// removal plane or not finite, for `escape` to say. Testing this first
/// is branch-free, for the passes over every sphere.
pub fn staying_box(domain: &Domain, discharge: Option<Discharge>) -> (Vec3, Vec3) {
    let mut lowest = domain.min_m;
    if let Some(d) = discharge {
        lowest.z = lowest.z.max(d.remove_below_z_m);
    }
    (lowest, domain.max_m)
}

/// Whether `x` is inside the box (bounds included) of `staying_box`.
#[inline]
pub fn stays(x: &Vec3, (lowest, highest): &(Vec3, Vec3)) -> bool {
    (x.x >= lowest.x)
        & (x.y >= lowest.y)
        & (x.z >= lowest.z)
        & (x.x <= highest.x)
        & (x.y <= highest.y)
        & (x.z <= highest.z)
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Model {
    /// Soft-sphere DEM with velocity Verlet.
    Dem(ContactLaw),
    /// Position Verlet and Jacobi relaxation of overlaps.
    Relaxation {
        iterations: u32,
        relaxation_factor: f64,
    },
}

impl Model {
    /// The position-based relaxation, which keeps previous positions and
    /// no contact forces.
    pub fn is_relaxation(&self) -> bool {
        matches!(self, Model::Relaxation { .. })
    }

    pub fn name(&self) -> &'static str {
        match self {
            Model::Dem(ContactLaw::HertzMindlin) => "hertz-mindlin",
            Model::Dem(ContactLaw::Hooke { .. }) => "hooke",
            Model::Relaxation { .. } => "relaxation",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct RunSettings {
    pub dt_s: f64,
    pub dt_is_auto: bool,
    /// With `dt_s = "auto"`: `rayleigh_fraction` × the Rayleigh time, of
    /// which `dt_s` is the largest divisor of the sample interval below.
    pub dt_auto_limit_s: Option<f64>,
    pub steps: u64,
    pub model: Model,
    /// How friction bounds the tangential force (DEM models only).
    pub tangential: TangentialLaw,
    pub grid: GridKind,
    pub max_contacts_per_particle: usize,
    /// Verlet-list skin of the CPU engine (see engine::cpu::neighbours).
    pub neighbour_skin_m: f64,
    /// Bounds of the numerical-safety check (engine::safety).
    pub max_speed_m_s: f64,
    pub max_overlap_per_radius: f64,
}

/// Default of `particles.max_initial_overlap`: sphere files with larger
/// overlaps are refused (they would start with a violent release).
pub const DEFAULT_MAX_INITIAL_OVERLAP: f64 = 0.05;

/// Most contact slots a sphere may have (beyond this, tables of a few
/// spheres would already fill memory).
pub const MAX_CONTACT_SLOTS: usize = 4096;

/// Most time steps a run may have (beyond, a run would never end, and
/// step counts would lose their exactness in f64 times).
pub const MAX_STEPS: u64 = 1_000_000_000_000;

/// Default Verlet skin as a fraction of the largest radius (chosen by
/// `talus bench`, see docs/cost-model.md).
pub const DEFAULT_SKIN_PER_MAX_RADIUS: f64 = 0.25;

#[derive(Debug, Clone, PartialEq)]
pub struct OutputSettings {
    pub sample_every_steps: u64,
    pub snapshot_steps: Vec<u64>,
    pub trajectory_ids: Vec<usize>,
}

/// How strictly to load.
#[derive(Debug, Clone, Copy, Default)]
pub struct LoadOptions {
    /// Accept a time step above the Rayleigh limit.
    pub force_dt: bool,
    /// Which realization of the setup to load (see `realization`): 0 is
    /// the scenario as written.
    pub realization: u32,
}

impl Scenario {
    /// Reads, validates and sets up a scenario. Nothing is written.
    pub fn load(path: &Path, options: LoadOptions) -> Result<Scenario, InputError> {
        let (bytes, text) = read_text(path)?;
        let spec: ScenarioSpec = toml::from_str(&text).map_err(|e| {
            crate::error::toml_error(path, &text, &e, "see the scenario format in README.md")
        })?;
        let file_sha256 = crate::io::sha256_hex(&bytes);
        Validator {
            file: path,
            realization: options.realization,
        }
        .scenario(spec, file_sha256, options)
    }

    /// Loads the scenario with its TOML edited first (a deliberate change of
    /// its physics, `talus validate --perturb`): the edited setup is checked
    /// by the same rules, and every derived quantity (steps, sample
    /// intervals, event steps) follows the edit. The file's hash stays the
    /// unedited file's, so the run is still matched with its references.
    pub fn load_edited(
        path: &Path,
        options: LoadOptions,
        edit: impl FnOnce(&mut toml::Table) -> Result<(), String>,
    ) -> Result<Scenario, InputError> {
        let (bytes, text) = read_text(path)?;
        let mut table: toml::Table = toml::from_str(&text).map_err(|e| {
            crate::error::toml_error(path, &text, &e, "see the scenario format in README.md")
        })?;
        edit(&mut table).map_err(|why| {
            InputError::new(path, Location::File, why, "change a key the scenario has")
        })?;
        let spec: ScenarioSpec = table.try_into().map_err(|e: toml::de::Error| {
            InputError::new(
                path,
                Location::File,
                format!("the edited scenario: {e}"),
                "give an edit the format allows",
            )
        })?;
        Validator {
            file: path,
            realization: options.realization,
        }
        .scenario(spec, crate::io::sha256_hex(&bytes), options)
    }

    /// Total mass of the initial spheres, kg.
    pub fn total_mass_kg(&self) -> f64 {
        (0..self.spheres.len()).map(|id| self.mass_kg(id)).sum()
    }

    /// The material of sphere `id`.
    pub fn material_of(&self, id: usize) -> &Material {
        &self.particle_materials[self.sphere_materials[id] as usize]
    }

    /// The mass of sphere `id`, kg.
    pub fn mass_kg(&self, id: usize) -> f64 {
        sphere_mass_kg(
            self.spheres[id].radius_m,
            self.material_of(id).density_kg_m3,
        )
    }

    /// The contact of two spheres of materials a and b (indices into
    /// `particle_materials`).
    pub fn sphere_pair(&self, a: usize, b: usize) -> &PairMaterial {
        &self.sphere_pairs[a * self.particle_materials.len() + b]
    }

    pub fn duration_s(&self) -> f64 {
        self.run.steps as f64 * self.run.dt_s
    }

    pub fn max_radius_m(&self) -> f64 {
        self.spheres.iter().map(|s| s.radius_m).fold(0.0, f64::max)
    }
}

/// A scenario file's bytes and its text, or why it cannot be read.
fn read_text(path: &Path) -> Result<(Vec<u8>, String), InputError> {
    let bytes = std::fs::read(path).map_err(|e| {
        InputError::new(
            path,
            Location::File,
            format!("cannot read the scenario: {e}"),
            "check the path",
        )
    })?;
    let text = String::from_utf8(bytes.clone()).map_err(|_| {
        InputError::new(
            path,
            Location::File,
            "not UTF-8 text",
            "save the file as UTF-8",
        )
    })?;
    Ok((bytes, text))
}

pub fn sphere_mass_kg(radius_m: f64, density_kg_m3: f64) -> f64 {
    density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3)
}
