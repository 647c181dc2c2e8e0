//! Scenarios: the TOML file (`spec`), its validation into a `Scenario` with
//! SI values, and the setup of the initial spheres (from a sphere file, or a
//! seeded size distribution and random sequential addition).

pub mod cells;
pub mod distribution;
pub mod insertion;
pub mod names;
pub mod realization;
pub mod spec;

use std::path::{Path, PathBuf};

use crate::error::{InputError, Location};
use crate::physics::law::ContactLaw;
use crate::physics::material::{Material, PairMaterial};
use crate::physics::sphere::Sphere;
use crate::physics::timestep::{rayleigh_time_s, MAX_RAYLEIGH_FRACTION};
use crate::physics::walls::{Hole, Revolution, WallGeometry};
use crate::physics::Vec3;
use crate::spheres;
use distribution::{SeededRng, SizeDistribution};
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
    pub particle_material: Material,
    /// The effective properties of a sphere–sphere contact, derived once
    /// here for every engine, exporter and report.
    pub sphere_pair: PairMaterial,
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
    /// The effective properties of a sphere's contact with this wall (the
    /// wall's restitution and friction govern it).
    pub pair: PairMaterial,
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
        self.spheres
            .iter()
            .map(|s| sphere_mass_kg(s.radius_m, self.particle_material.density_kg_m3))
            .sum()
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

/// Checks a parsed spec; every error names the key.
struct Validator<'a> {
    file: &'a Path,
    realization: u32,
}

impl Validator<'_> {
    fn err(&self, key: &str, message: impl Into<String>, fix: impl Into<String>) -> InputError {
        InputError::key(self.file, key, message, fix)
    }

    fn finite(&self, key: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() {
            Ok(v)
        } else {
            Err(self.err(
                key,
                format!("{v} is not a finite number"),
                "give a finite value",
            ))
        }
    }

    fn positive(&self, key: &str, v: f64) -> Result<f64, InputError> {
        if self.finite(key, v)? > 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("{v} must be > 0"), "give a positive value"))
        }
    }

    fn non_negative(&self, key: &str, v: f64) -> Result<f64, InputError> {
        if self.finite(key, v)? >= 0.0 {
            Ok(v)
        } else {
            Err(self.err(key, format!("{v} must be >= 0"), "give a value >= 0"))
        }
    }

    /// A name that reaches generated files (see `names`).
    fn name(&self, key: &str, value: &str) -> Result<(), InputError> {
        match names::name_problem(value) {
            None => Ok(()),
            Some(problem) => Err(self.err(
                key,
                format!("the name {value:?} {problem}"),
                names::NAME_FIX,
            )),
        }
    }

    fn vec3(&self, key: &str, v: [f64; 3]) -> Result<Vec3, InputError> {
        for x in v {
            self.finite(key, x)?;
        }
        Ok(Vec3::from(v))
    }

    fn ordered_box(
        &self,
        key: &str,
        lo: [f64; 3],
        hi: [f64; 3],
    ) -> Result<(Vec3, Vec3), InputError> {
        let (lo, hi) = (self.vec3(key, lo)?, self.vec3(key, hi)?);
        for a in 0..3 {
            if lo[a] >= hi[a] {
                return Err(self.err(
                    key,
                    format!(
                        "min {:?} is not below max {:?} on axis {}",
                        lo[a],
                        hi[a],
                        "xyz".as_bytes()[a] as char
                    ),
                    "every component of the minimum corner must be below the maximum corner",
                ));
            }
        }
        Ok((lo, hi))
    }

    fn scenario(
        &self,
        spec: ScenarioSpec,
        file_sha256: String,
        options: LoadOptions,
    ) -> Result<Scenario, InputError> {
        self.name("name", &spec.name)?;
        if let Some(problem) = names::free_text_problem(&spec.description) {
            return Err(self.err(
                "description",
                format!("the description {problem}"),
                "write the description on one line, without control characters",
            ));
        }
        let gravity_m_s2 = self.vec3("gravity_m_s2", spec.gravity_m_s2)?;
        let (min_m, max_m) = self.ordered_box("domain", spec.domain.min_m, spec.domain.max_m)?;
        let domain = Domain { min_m, max_m };
        if spec.materials.is_empty() {
            return Err(self.err(
                "materials",
                "no material is defined",
                "add a [materials.NAME] table",
            ));
        }
        let mut materials = Vec::new();
        for (name, m) in &spec.materials {
            self.name(&format!("materials.{name:?}"), name)?;
            materials.push(self.material(name, m)?);
        }
        let material_named = |key: &str, name: &str| {
            materials
                .iter()
                .find(|m| m.name == name)
                .cloned()
                .ok_or_else(|| {
                    self.err(
                        key,
                        format!("no material named {name:?}"),
                        format!(
                            "use one of: {}",
                            materials
                                .iter()
                                .map(|m| m.name.as_str())
                                .collect::<Vec<_>>()
                                .join(", ")
                        ),
                    )
                })
        };
        let particle_material = material_named("particles.material", &spec.particles.material)?;
        let (spheres, sphere_lines) = self.spheres(&spec.particles, &domain)?;

        let mut walls = Vec::new();
        let mut wall_names: Vec<&str> = Vec::new();
        for (k, w) in spec.walls.iter().enumerate() {
            let key = format!("walls[{k}]");
            self.name(&format!("{key}.name"), &w.name)?;
            if wall_names.contains(&w.name.as_str()) {
                return Err(self.err(
                    &format!("{key}.name"),
                    format!("a second wall is named {:?}", w.name),
                    "give every wall its own name",
                ));
            }
            wall_names.push(&w.name);
            let material = match &w.material {
                Some(name) => material_named(&format!("{key}.material"), name)?,
                None => particle_material.clone(),
            };
            for geometry in self.wall_geometry(&format!("{key}.shape"), &w.shape, &domain)? {
                walls.push(Wall {
                    name: w.name.clone(),
                    geometry,
                    material: material.clone(),
                    pair: PairMaterial::between(&particle_material, &material, &material),
                    enabled: w.enabled,
                });
            }
        }

        if walls.len() > MAX_WALL_SURFACES {
            return Err(self.err(
                "walls",
                format!(
                    "{} wall surfaces (a box is up to 6), more than the {MAX_WALL_SURFACES} an engine tracks per sphere",
                    walls.len()
                ),
                format!("use at most {MAX_WALL_SURFACES} wall surfaces"),
            ));
        }
        self.initial_wall_overlaps(&spec.particles, &spheres, sphere_lines.as_deref(), &walls)?;
        self.grid_fits(&domain, &spheres)?;

        let min_radius = spheres
            .iter()
            .map(|s| s.radius_m)
            .fold(f64::INFINITY, f64::min);
        let rayleigh = rayleigh_time_s(
            min_radius,
            particle_material.density_kg_m3,
            particle_material.youngs_modulus_pa,
            particle_material.poisson_ratio,
        );
        let max_radius = spheres.iter().map(|s| s.radius_m).fold(0.0, f64::max);
        let sample_interval =
            self.positive("output.sample_interval_s", spec.output.sample_interval_s)?;
        let (run, sample_every_steps) = self.run(
            &spec.run,
            sample_interval,
            rayleigh,
            (min_radius, max_radius),
            options,
        )?;
        let step_of = |key: &str, t: f64| -> Result<u64, InputError> {
            self.non_negative(key, t)?;
            let step = (t / run.dt_s).round() as u64;
            if step > run.steps {
                return Err(self.err(
                    key,
                    format!(
                        "{t} s is after the end of the run ({} s)",
                        run.steps as f64 * run.dt_s
                    ),
                    "give a time within run.duration_s",
                ));
            }
            Ok(step)
        };

        let mut events = Vec::new();
        for (k, e) in spec.events.iter().enumerate() {
            let key = format!("events[{k}]");
            let step = step_of(&format!("{key}.t_s"), e.t_s)?;
            let wall_indices: Vec<usize> = (0..walls.len())
                .filter(|&w| walls[w].name == e.wall)
                .collect();
            if wall_indices.is_empty() {
                return Err(self.err(
                    &format!("{key}.wall"),
                    format!("no wall named {:?}", e.wall),
                    format!("use one of: {}", wall_names.join(", ")),
                ));
            }
            if let Some(other) = events
                .iter()
                .position(|o: &WallEvent| o.step == step && o.wall_name == e.wall)
            {
                return Err(self.err(
                    &format!("{key}.t_s"),
                    format!(
                        "events[{other}] switches wall {:?} at the same step ({step}): which one wins is undefined",
                        e.wall
                    ),
                    "give each wall at most one event per time",
                ));
            }
            events.push(WallEvent {
                step,
                wall_name: e.wall.clone(),
                wall_indices,
                enabled: e.enabled,
            });
        }
        events.sort_by_key(|e| e.step);

        let discharge = match &spec.discharge {
            None => None,
            Some(d) => {
                let count_below_z_m =
                    self.finite("discharge.count_below_z_m", d.count_below_z_m)?;
                let remove_below_z_m =
                    self.finite("discharge.remove_below_z_m", d.remove_below_z_m)?;
                if remove_below_z_m > count_below_z_m || remove_below_z_m <= domain.min_m.z {
                    return Err(self.err(
                        "discharge.remove_below_z_m",
                        format!(
                            "{remove_below_z_m} m must lie between the domain floor ({} m) and count_below_z_m ({count_below_z_m} m)",
                            domain.min_m.z
                        ),
                        "remove spheres below the counting plane and inside the domain",
                    ));
                }
                Some(Discharge {
                    count_below_z_m,
                    remove_below_z_m,
                })
            }
        };

        let mut snapshot_steps = Vec::new();
        for (k, &t) in spec.output.snapshot_times_s.iter().enumerate() {
            let key = format!("output.snapshot_times_s[{k}]");
            let step = step_of(&key, t)?;
            // The reference codes dump at one fixed interval: a snapshot
            // is taken at a sample, in every engine alike.
            let intervals = t / sample_interval;
            if step % sample_every_steps != 0
                || (intervals - intervals.round()).abs() > 1e-6 * intervals.max(1.0)
            {
                return Err(self.err(
                    &key,
                    format!(
                        "{t} s is not a whole number of sample intervals ({sample_interval} s)"
                    ),
                    format!(
                        "give a multiple of output.sample_interval_s, e.g. {} s",
                        intervals.round() * sample_interval
                    ),
                ));
            }
            snapshot_steps.push(step);
        }
        snapshot_steps.sort_unstable();
        snapshot_steps.dedup();
        for (k, &id) in spec.output.trajectory_ids.iter().enumerate() {
            if id >= spheres.len() {
                return Err(self.err(
                    &format!("output.trajectory_ids[{k}]"),
                    format!(
                        "there is no sphere {id} (ids run from 0 to {})",
                        spheres.len() - 1
                    ),
                    "name existing sphere ids",
                ));
            }
        }

        Ok(Scenario {
            name: spec.name,
            description: spec.description,
            path: self.file.to_path_buf(),
            file_sha256,
            gravity_m_s2,
            domain,
            sphere_pair: PairMaterial::between(
                &particle_material,
                &particle_material,
                &particle_material,
            ),
            particle_material,
            spheres,
            walls,
            events,
            discharge,
            run,
            output: OutputSettings {
                sample_every_steps,
                snapshot_steps,
                trajectory_ids: spec.output.trajectory_ids,
            },
            rayleigh_time_s: rayleigh,
            realization: self.realization,
        })
    }

    fn material(&self, name: &str, m: &MaterialSpec) -> Result<Material, InputError> {
        let key = |k: &str| format!("materials.{name}.{k}");
        let poisson_ratio = self.finite(&key("poisson_ratio"), m.poisson_ratio)?;
        if !(0.0..0.5).contains(&poisson_ratio) {
            return Err(self.err(
                &key("poisson_ratio"),
                format!("{poisson_ratio} is outside [0, 0.5)"),
                "give a Poisson ratio in [0, 0.5)",
            ));
        }
        let restitution = self.finite(&key("restitution"), m.restitution)?;
        // LIGGGHTS refuses e <= 0.05; keep every engine able to run the setup.
        if !(restitution > 0.05 && restitution <= 1.0) {
            return Err(self.err(
                &key("restitution"),
                format!("{restitution} is outside (0.05, 1]"),
                "give a restitution coefficient in (0.05, 1]",
            ));
        }
        Ok(Material {
            name: name.to_string(),
            density_kg_m3: self.positive(&key("density_kg_m3"), m.density_kg_m3)?,
            youngs_modulus_pa: self.positive(&key("youngs_modulus_pa"), m.youngs_modulus_pa)?,
            poisson_ratio,
            restitution,
            friction: self.non_negative(&key("friction"), m.friction)?,
        })
    }

    /// The initial spheres, with the line of each in the sphere file when
    /// they come from one.
    fn spheres(
        &self,
        p: &ParticlesSpec,
        domain: &Domain,
    ) -> Result<(Vec<Sphere>, Option<Vec<u64>>), InputError> {
        let generated = p.count.is_some()
            || p.distribution.is_some()
            || p.insertion.is_some()
            || p.seed.is_some();
        let spheres = match (&p.file, generated) {
            (Some(_), true) => return Err(self.err(
                "particles",
                "both `file` and generation keys (count, seed, distribution, insertion) are given",
                "either read spheres from `file` or generate them, not both",
            )),
            (None, false) => {
                return Err(self.err(
                    "particles",
                    "neither `file` nor `count` + `seed` + `distribution` + `insertion` is given",
                    "name a sphere CSV in `file`, or describe how to generate spheres",
                ))
            }
            (Some(file), false) => {
                let base = self.file.parent().unwrap_or(Path::new("."));
                let (mut spheres, lines) = self.checked_sphere_file(&base.join(file), p, domain)?;
                realization::perturb_velocities(&mut spheres, self.realization);
                return Ok((spheres, lines));
            }
            (None, true) => self.generate(p, domain)?,
        };
        if p.max_initial_overlap.is_some() {
            return Err(self.err(
                "particles.max_initial_overlap",
                "applies to a sphere `file` only (generated spheres never overlap)",
                "remove the key, or read the spheres from a file",
            ));
        }
        for (id, s) in spheres.iter().enumerate() {
            if !domain.contains(&s.position_m) {
                return Err(self.err(
                    "particles",
                    format!(
                        "sphere {id} at {:?} m is outside the domain",
                        s.position_m.as_slice()
                    ),
                    "move it inside [domain] or enlarge the domain",
                ));
            }
        }
        Ok((spheres, None))
    }

    /// Refuses a domain whose neighbour grid (cells of the largest
    /// diameter, the smallest any engine uses) would need more than
    /// `cells::MAX_GRID_CELLS` cells.
    fn grid_fits(&self, domain: &Domain, spheres: &[Sphere]) -> Result<(), InputError> {
        let cell_m = 2.0 * spheres.iter().map(|s| s.radius_m).fold(0.0, f64::max);
        if cells::grid_dims(&domain.min_m, &domain.max_m, cell_m).is_some() {
            return Ok(());
        }
        let count = cells::cell_count(&domain.min_m, &domain.max_m, cell_m);
        let extent = domain.max_m - domain.min_m;
        Err(self.err(
            "domain",
            format!(
                "a domain of {:.4} x {:.4} x {:.4} m in cells of {cell_m:.3e} m (the largest diameter) needs {count:.3e} grid cells, {:.3e} GiB of cell tables; at most {} cells ({} GiB) are allowed",
                extent.x,
                extent.y,
                extent.z,
                count * cells::BYTES_PER_CELL as f64 / (1u64 << 30) as f64,
                cells::MAX_GRID_CELLS,
                (cells::MAX_GRID_CELLS * cells::BYTES_PER_CELL) >> 30
            ),
            "shrink the domain to the region the spheres can reach (spheres that leave it are removed), or use larger spheres",
        ))
    }

    /// Refuses spheres that start inside a wall switched on at t = 0 by
    /// more than `particles.max_initial_overlap` of their radius (the
    /// default for a file; none for generated spheres, whose insertion
    /// region must keep clear of the walls). `run` would stop on them at
    /// t = 0; `check` and `export` must refuse them as well.
    fn initial_wall_overlaps(
        &self,
        p: &ParticlesSpec,
        spheres: &[Sphere],
        lines: Option<&[u64]>,
        walls: &[Wall],
    ) -> Result<(), InputError> {
        let enabled: Vec<(usize, WallGeometry)> = walls
            .iter()
            .enumerate()
            .filter(|(_, w)| w.enabled)
            .map(|(k, w)| (k, w.geometry))
            .collect();
        let geometries: Vec<WallGeometry> = enabled.iter().map(|(_, g)| *g).collect();
        let limit = match (lines, p.max_initial_overlap) {
            (Some(_), Some(v)) => v,
            (Some(_), None) => DEFAULT_MAX_INITIAL_OVERLAP,
            (None, _) => 0.0,
        };
        let contacts = crate::metrics::contacts::Contacts::find(spheres, &geometries);
        let worst = contacts
            .walls
            .iter()
            .filter(|c| c.overlap_m > limit * spheres[c.i].radius_m)
            .min_by_key(|c| c.i);
        let Some(c) = worst else { return Ok(()) };
        let wall = &walls[enabled[c.wall].0];
        let ratio = c.overlap_m / spheres[c.i].radius_m;
        let what = format!(
            "sphere {} at {:?} m starts inside wall {:?} by {:.3e} m, {ratio:.3} of its radius (limit {limit})",
            c.i,
            spheres[c.i].position_m.as_slice(),
            wall.name,
            c.overlap_m
        );
        Err(match (lines, &p.file) {
            (Some(lines), Some(file)) => InputError::line(
                &self.file.parent().unwrap_or(Path::new(".")).join(file),
                lines[c.i],
                what,
                "move the sphere off the wall, move the wall, or raise particles.max_initial_overlap",
            ),
            _ => self.err(
                "particles.insertion",
                format!("{what}: the insertion region reaches into the wall"),
                "keep the insertion region at least one largest radius clear of every wall switched on at t = 0",
            ),
        })
    }

    /// The spheres of a CSV file; a sphere outside the domain, or two that
    /// overlap more than `particles.max_initial_overlap`, is refused with
    /// its line.
    fn checked_sphere_file(
        &self,
        path: &Path,
        p: &ParticlesSpec,
        domain: &Domain,
    ) -> Result<(Vec<Sphere>, Option<Vec<u64>>), InputError> {
        let rows = spheres::read_csv_with_lines(path)?;
        let limit = match p.max_initial_overlap {
            Some(v) => self.non_negative("particles.max_initial_overlap", v)?,
            None => DEFAULT_MAX_INITIAL_OVERLAP,
        };
        for (line, s) in &rows {
            if !domain.contains(&s.position_m) {
                return Err(InputError::line(
                    path,
                    *line,
                    format!(
                        "the sphere at {:?} m is outside the domain {:?} .. {:?} m",
                        s.position_m.as_slice(),
                        domain.min_m.as_slice(),
                        domain.max_m.as_slice()
                    ),
                    "move it inside the scenario's [domain], or enlarge the domain",
                ));
            }
        }
        let spheres: Vec<Sphere> = rows.iter().map(|(_, s)| *s).collect();
        let contacts = crate::metrics::contacts::Contacts::find(&spheres, &[]);
        let worst = contacts
            .pairs
            .iter()
            .map(|c| {
                let smaller = spheres[c.i].radius_m.min(spheres[c.j].radius_m);
                (c, c.overlap_m / smaller)
            })
            .filter(|(_, ratio)| *ratio > limit)
            .min_by_key(|(c, _)| (c.i.min(c.j), c.i.max(c.j)));
        if let Some((c, ratio)) = worst {
            let (a, b) = (c.i.min(c.j), c.i.max(c.j));
            return Err(InputError::line(
                path,
                rows[b].0,
                format!(
                    "this sphere overlaps the one on line {} by {:.3e} m, {ratio:.3} of the smaller radius (limit {limit})",
                    rows[a].0, c.overlap_m
                ),
                "separate the spheres, or raise particles.max_initial_overlap",
            ));
        }
        Ok((spheres, Some(rows.iter().map(|(line, _)| *line).collect())))
    }

    fn generate(&self, p: &ParticlesSpec, domain: &Domain) -> Result<Vec<Sphere>, InputError> {
        let missing = |k: &str| {
            self.err(
                &format!("particles.{k}"),
                "is required to generate spheres",
                format!("add particles.{k}"),
            )
        };
        let count = p.count.ok_or_else(|| missing("count"))?;
        if count == 0 {
            return Err(self.err("particles.count", "0 spheres", "give at least one sphere"));
        }
        let seed = p.seed.ok_or_else(|| missing("seed"))?;
        let distribution = self.distribution(
            p.distribution
                .as_ref()
                .ok_or_else(|| missing("distribution"))?,
        )?;
        let ins = p.insertion.as_ref().ok_or_else(|| missing("insertion"))?;
        let (lo, hi) =
            self.ordered_box("particles.insertion", ins.region_min_m, ins.region_max_m)?;
        if !domain.contains(&lo) || !domain.contains(&hi) {
            return Err(self.err(
                "particles.insertion",
                "the insertion region reaches outside the domain",
                "keep region_min_m and region_max_m inside [domain]",
            ));
        }
        let gap = self.non_negative("particles.insertion.min_gap_m", ins.min_gap_m)?;
        let speed = self.non_negative(
            "particles.insertion.initial_speed_m_s",
            ins.initial_speed_m_s,
        )?;
        let r_max = distribution.max_radius_m();
        let extent = hi - lo;
        if extent.min() < 2.0 * r_max {
            return Err(self.err(
                "particles.insertion",
                format!(
                    "the region ({:?} m) is narrower than the largest sphere's diameter ({} m)",
                    extent.as_slice(),
                    2.0 * r_max
                ),
                "enlarge the region or reduce the radii",
            ));
        }

        // Before drawing any radius (a huge count must not exhaust memory):
        // even the smallest spheres could not be placed beyond 45 %.
        let smallest = 4.0 / 3.0 * std::f64::consts::PI * distribution.min_radius_m().powi(3);
        let most = (0.45 * extent.x * extent.y * extent.z / smallest).floor();
        if count as f64 > most {
            return Err(self.err(
                "particles.count",
                format!("{count} spheres cannot fit in the insertion region: even at the smallest radius at most {most:.0} do"),
                "enlarge particles.insertion's region, or use fewer or smaller spheres",
            ));
        }
        let mut rng = SeededRng::for_realization(seed, self.realization);
        let radii: Vec<f64> = (0..count).map(|_| distribution.sample(&mut rng)).collect();
        // Quick refusal of hopeless requests: random sequential addition jams
        // near a solid fraction of 0.38 (monodisperse); polydispersity helps
        // a little, so refuse above 0.45 without trying.
        let solid: f64 = radii
            .iter()
            .map(|r| 4.0 / 3.0 * std::f64::consts::PI * (r + 0.5 * gap).powi(3))
            .sum();
        let fraction = solid / (extent.x * extent.y * extent.z);
        if fraction > 0.45 {
            return Err(self.err("particles.insertion", format!("{count} spheres fill {:.0} % of the region; random sequential addition cannot place more than about 40 %", 100.0 * fraction), "enlarge the region, or use fewer or smaller spheres"));
        }
        let centres = insertion::random_sequential_addition(&radii, lo, hi, gap, ins.max_attempts, &mut rng)
            .map_err(|f| self.err("particles.insertion", format!("sphere {} of {count} found no room after {} attempts (the region is {:.0} % full)", f.index, f.attempts, 100.0 * fraction), "enlarge the region, reduce count or min_gap_m, or raise max_attempts"))?;
        Ok(radii
            .iter()
            .zip(centres)
            .map(|(&r, c)| {
                let mut s = Sphere::at_rest(c, r);
                if speed > 0.0 {
                    s.velocity_m_s = speed * insertion::random_direction(&mut rng);
                }
                s
            })
            .collect())
    }

    fn distribution(&self, d: &DistributionSpec) -> Result<SizeDistribution, InputError> {
        let k = |name: &str| format!("particles.distribution.{name}");
        let range = |min: f64, max: f64| -> Result<(), InputError> {
            self.positive(&k("min_m"), min)?;
            self.positive(&k("max_m"), max)?;
            if min > max {
                return Err(self.err(
                    &k("min_m"),
                    format!("min_m = {min} is above max_m = {max}"),
                    "give min_m <= max_m",
                ));
            }
            Ok(())
        };
        Ok(match d {
            DistributionSpec::Uniform { min_m, max_m } => {
                range(*min_m, *max_m)?;
                SizeDistribution::Uniform {
                    min_m: *min_m,
                    max_m: *max_m,
                }
            }
            DistributionSpec::Lognormal {
                median_m,
                sigma,
                min_m,
                max_m,
            } => {
                range(*min_m, *max_m)?;
                let d = SizeDistribution::Lognormal {
                    median_m: self.positive(&k("median_m"), *median_m)?,
                    sigma: self.positive(&k("sigma"), *sigma)?,
                    min_m: *min_m,
                    max_m: *max_m,
                };
                if d.acceptance() < 1e-3 {
                    return Err(self.err(
                        &k("min_m"),
                        format!(
                            "only {:.1e} of the lognormal lies within [min_m, max_m]",
                            d.acceptance()
                        ),
                        "widen the cut-offs around median_m",
                    ));
                }
                d
            }
            DistributionSpec::Discrete {
                radii_m,
                weights,
                by,
            } => {
                if radii_m.is_empty() || radii_m.len() != weights.len() {
                    return Err(self.err(
                        &k("radii_m"),
                        format!("{} radii and {} weights", radii_m.len(), weights.len()),
                        "give one weight per radius, at least one of each",
                    ));
                }
                for r in radii_m {
                    self.positive(&k("radii_m"), *r)?;
                }
                for w in weights {
                    self.non_negative(&k("weights"), *w)?;
                }
                if weights.iter().sum::<f64>() <= 0.0 {
                    return Err(self.err(
                        &k("weights"),
                        "all weights are zero",
                        "give at least one positive weight",
                    ));
                }
                match by {
                    WeightBasis::Count => {
                        SizeDistribution::discrete_by_count(radii_m.clone(), weights)
                    }
                    WeightBasis::Mass => {
                        SizeDistribution::discrete_by_mass(radii_m.clone(), weights)
                    }
                }
            }
        })
    }

    fn wall_geometry(
        &self,
        key: &str,
        shape: &ShapeSpec,
        domain: &Domain,
    ) -> Result<Vec<WallGeometry>, InputError> {
        let k = |name: &str| format!("{key}.{name}");
        Ok(match shape {
            ShapeSpec::Plane {
                point_m,
                normal,
                hole,
            } => {
                let point_m = self.vec3(&k("point_m"), *point_m)?;
                let n = self.vec3(&k("normal"), *normal)?;
                if n.norm() == 0.0 {
                    return Err(self.err(
                        &k("normal"),
                        "the normal is zero",
                        "give a non-zero normal",
                    ));
                }
                let normal = n.normalize();
                match hole {
                    None => vec![WallGeometry::HalfSpace { point_m, normal }],
                    Some(hole) => {
                        if normal.x != 0.0 || normal.y != 0.0 {
                            return Err(self.err(
                                &k("normal"),
                                "a plane with a hole must be horizontal",
                                "use normal = [0, 0, 1]",
                            ));
                        }
                        let hole = match *hole {
                            HoleSpec::Circle { radius_m } => Hole::Circle {
                                radius_m: self.positive(&k("hole.radius_m"), radius_m)?,
                            },
                            HoleSpec::Rectangle { size_x_m, size_y_m } => Hole::Rectangle {
                                half_x_m: 0.5 * self.positive(&k("hole.size_x_m"), size_x_m)?,
                                half_y_m: 0.5 * self.positive(&k("hole.size_y_m"), size_y_m)?,
                            },
                        };
                        // The plate spans the domain's x–y extent; the
                        // hole must leave some of it on every side.
                        let (lo, hi) = (domain.min_m, domain.max_m);
                        let (hx, hy) = match hole {
                            Hole::Circle { radius_m } => (radius_m, radius_m),
                            Hole::Rectangle { half_x_m, half_y_m } => (half_x_m, half_y_m),
                        };
                        if point_m.x - hx <= lo.x
                            || point_m.x + hx >= hi.x
                            || point_m.y - hy <= lo.y
                            || point_m.y + hy >= hi.y
                        {
                            return Err(self.err(
                                &k("hole"),
                                format!(
                                    "the hole spans x {:.4} .. {:.4} m, y {:.4} .. {:.4} m, reaching the domain's side (x {} .. {} m, y {} .. {} m): the plate would have no rim",
                                    point_m.x - hx,
                                    point_m.x + hx,
                                    point_m.y - hy,
                                    point_m.y + hy,
                                    lo.x,
                                    hi.x,
                                    lo.y,
                                    hi.y
                                ),
                                "make the hole smaller than the domain's x–y extent, or move point_m",
                            ));
                        }
                        vec![WallGeometry::HoledPlate {
                            center_m: point_m,
                            hole,
                        }]
                    }
                }
            }
            ShapeSpec::Box {
                min_m,
                max_m,
                open_faces,
            } => {
                let (lo, hi) = self.ordered_box(key, *min_m, *max_m)?;
                const FACES: [&str; 6] = ["-x", "+x", "-y", "+y", "-z", "+z"];
                for face in open_faces {
                    if !FACES.contains(&face.as_str()) {
                        return Err(self.err(
                            &k("open_faces"),
                            format!("unknown face `{face}`"),
                            "use any of -x, +x, -y, +y, -z, +z",
                        ));
                    }
                }
                let mut faces = Vec::new();
                for (f, name) in FACES.iter().enumerate() {
                    if open_faces.iter().any(|o| o == name) {
                        continue;
                    }
                    let axis = f / 2;
                    let (point_m, sign) = if f % 2 == 0 { (lo, 1.0) } else { (hi, -1.0) };
                    let mut normal = Vec3::zeros();
                    normal[axis] = sign;
                    faces.push(WallGeometry::HalfSpace { point_m, normal });
                }
                faces
            }
            ShapeSpec::Cylinder {
                center_xy_m,
                radius_m,
                z_min_m,
                z_max_m,
            } => {
                let r = self.positive(&k("radius_m"), *radius_m)?;
                self.revolution(key, *center_xy_m, *z_min_m, r, *z_max_m, r)?
            }
            ShapeSpec::Cone {
                center_xy_m,
                z_bottom_m,
                radius_bottom_m,
                z_top_m,
                radius_top_m,
            } => {
                let rb = self.non_negative(&k("radius_bottom_m"), *radius_bottom_m)?;
                let rt = self.non_negative(&k("radius_top_m"), *radius_top_m)?;
                if rb == 0.0 && rt == 0.0 {
                    return Err(self.err(
                        &k("radius_top_m"),
                        "both radii are zero",
                        "give the cone a positive radius at one end",
                    ));
                }
                self.revolution(key, *center_xy_m, *z_bottom_m, rb, *z_top_m, rt)?
            }
        })
    }

    fn revolution(
        &self,
        key: &str,
        c: [f64; 2],
        z_bottom_m: f64,
        radius_bottom_m: f64,
        z_top_m: f64,
        radius_top_m: f64,
    ) -> Result<Vec<WallGeometry>, InputError> {
        for v in c {
            self.finite(&format!("{key}.center_xy_m"), v)?;
        }
        self.finite(&format!("{key}.z"), z_bottom_m)?;
        self.finite(&format!("{key}.z"), z_top_m)?;
        if z_bottom_m >= z_top_m {
            return Err(self.err(
                key,
                format!("the bottom height {z_bottom_m} m is not below the top height {z_top_m} m"),
                "give the lower height first",
            ));
        }
        Ok(vec![WallGeometry::Revolution(Revolution {
            center_xy_m: c,
            z_bottom_m,
            radius_bottom_m,
            z_top_m,
            radius_top_m,
        })])
    }

    /// The run's settings and the steps per sample. One rule for every
    /// command (check, run, export): the sample interval is a whole number
    /// of time steps and the duration a whole number of sample intervals;
    /// `dt_s = "auto"` takes the largest step at most `rayleigh_fraction`
    /// of the Rayleigh time that divides the sample interval (the rounding
    /// is kept in `dt_auto_limit_s`, and `talus check` shows it).
    fn run(
        &self,
        r: &RunSpec,
        sample_interval: f64,
        rayleigh_s: f64,
        (min_radius_m, max_radius_m): (f64, f64),
        options: LoadOptions,
    ) -> Result<(RunSettings, u64), InputError> {
        let duration = self.positive("run.duration_s", r.duration_s)?;
        let fraction = self.positive("run.rayleigh_fraction", r.rayleigh_fraction)?;
        if fraction > MAX_RAYLEIGH_FRACTION {
            return Err(self.err(
                "run.rayleigh_fraction",
                format!("{fraction} is above the limit {MAX_RAYLEIGH_FRACTION}"),
                format!("give a fraction <= {MAX_RAYLEIGH_FRACTION}"),
            ));
        }
        let (dt_s, dt_is_auto) = match r.dt_s {
            TimeStepSpec::Auto => {
                let steps_per_sample = (sample_interval / (fraction * rayleigh_s)).ceil().max(1.0);
                (sample_interval / steps_per_sample, true)
            }
            TimeStepSpec::Seconds(dt) => (self.positive("run.dt_s", dt)?, false),
        };
        let limit = MAX_RAYLEIGH_FRACTION * rayleigh_s;
        let model = self.model(&r.model)?;
        // The relaxation model has no contact stiffness: no Rayleigh limit.
        if dt_s > limit && !options.force_dt && !model.is_relaxation() {
            return Err(self.err("run.dt_s", format!("dt = {dt_s:e} s is above the stability limit {limit:e} s ({MAX_RAYLEIGH_FRACTION} × Rayleigh time {rayleigh_s:e} s)"), format!("use dt_s <= {limit:e}, dt_s = \"auto\", or pass --force")));
        }
        let steps_per_sample = (sample_interval / dt_s).round();
        if steps_per_sample < 1.0
            || (steps_per_sample * dt_s - sample_interval).abs() > 1e-6 * sample_interval
        {
            return Err(self.err(
                "output.sample_interval_s",
                format!("{sample_interval} s is not a whole number of time steps of {dt_s} s"),
                format!(
                    "make the interval a multiple of run.dt_s, e.g. {} s",
                    steps_per_sample.max(1.0) * dt_s
                ),
            ));
        }
        let intervals = duration / sample_interval;
        if intervals.round() < 1.0 || (intervals - intervals.round()).abs() > 1e-6 * intervals {
            return Err(self.err(
                "run.duration_s",
                format!(
                    "{duration} s is not a whole number of sample intervals ({sample_interval} s)"
                ),
                format!(
                    "give a multiple of output.sample_interval_s, e.g. {} s",
                    intervals.round().max(1.0) * sample_interval
                ),
            ));
        }
        let steps = intervals.round() * steps_per_sample;
        if steps > MAX_STEPS as f64 {
            return Err(self.err(
                "run.duration_s",
                format!("{steps:.3e} time steps of {dt_s:e} s"),
                format!(
                    "give at most {MAX_STEPS:e} steps: a shorter duration or a longer run.dt_s"
                ),
            ));
        }
        if r.max_contacts_per_particle > MAX_CONTACT_SLOTS {
            return Err(self.err(
                "run.max_contacts_per_particle",
                format!("{} slots per sphere", r.max_contacts_per_particle),
                format!("give at most {MAX_CONTACT_SLOTS} (a size ratio of 1:10 needs about 450)"),
            ));
        }
        if r.max_contacts_per_particle == 0 {
            return Err(self.err(
                "run.max_contacts_per_particle",
                "0 slots",
                "give at least 1 (24 suits size ratios up to about 1:2)",
            ));
        }
        let settings = RunSettings {
            dt_s,
            dt_is_auto,
            dt_auto_limit_s: dt_is_auto.then_some(fraction * rayleigh_s),
            steps: steps as u64,
            model,
            grid: r.grid,
            max_contacts_per_particle: r.max_contacts_per_particle,
            neighbour_skin_m: match r.neighbour_skin_m {
                Some(skin) => self.non_negative("run.neighbour_skin_m", skin)?,
                None => DEFAULT_SKIN_PER_MAX_RADIUS * max_radius_m,
            },
            max_speed_m_s: match r.max_speed_m_s {
                Some(v) => self.positive("run.max_speed_m_s", v)?,
                None => 0.5 * min_radius_m / dt_s,
            },
            max_overlap_per_radius: match r.max_overlap_per_radius {
                Some(v) => self.positive("run.max_overlap_per_radius", v)?,
                None => crate::physics::contact::MAX_OVERLAP_PER_RADIUS,
            },
        };
        Ok((settings, steps_per_sample as u64))
    }

    fn model(&self, m: &ModelSpec) -> Result<Model, InputError> {
        Ok(match *m {
            ModelSpec::HertzMindlin => Model::Dem(ContactLaw::HertzMindlin),
            ModelSpec::Hooke {
                characteristic_velocity_m_s,
            } => Model::Dem(ContactLaw::Hooke {
                characteristic_velocity_m_s: self.positive(
                    "run.model.characteristic_velocity_m_s",
                    characteristic_velocity_m_s,
                )?,
            }),
            ModelSpec::Relaxation {
                iterations,
                relaxation_factor,
            } => {
                if iterations == 0 {
                    return Err(self.err(
                        "run.model.iterations",
                        "0 iterations",
                        "give at least 1",
                    ));
                }
                let f = self.positive("run.model.relaxation_factor", relaxation_factor)?;
                if f > 1.0 {
                    return Err(self.err(
                        "run.model.relaxation_factor",
                        format!("{f} over-relaxes (above 1)"),
                        "give a factor in (0, 1]",
                    ));
                }
                Model::Relaxation {
                    iterations,
                    relaxation_factor: f,
                }
            }
        })
    }
}
