//! The scenario file's validation: a parsed spec (spec.rs) becomes a
//! checked `Scenario`, and every error names the key or line and the fix.
//! The checks are split by concern, each file a part of `Validator`'s
//! impl: the whole file here, the materials and particles in
//! particles.rs, the walls in walls.rs, the run's settings in run.rs.

mod particles;
mod run;
mod walls;

use std::path::Path;

use crate::error::InputError;
use crate::physics::material::{Material, PairMaterial, PairRules};
use crate::physics::timestep::rayleigh_time_s;
use crate::physics::Vec3;
use crate::scenario::spec::*;
use crate::scenario::*;

/// Checks a parsed spec; every error names the key.
pub(super) struct Validator<'a> {
    pub(super) file: &'a Path,
    pub(super) realization: u32,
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

    pub(super) fn scenario(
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
        let particles = self.particles(&spec.particles.0, &materials, &domain)?;
        let wall_materials: Vec<&str> = spec
            .walls
            .iter()
            .filter_map(|w| w.material.as_deref())
            .collect();
        let pair_rules = self.material_pairs(
            &spec.material_pairs,
            &materials,
            &particles,
            &wall_materials,
        )?;
        let n_materials = particles.materials.len();
        let mut sphere_pairs = Vec::with_capacity(n_materials * n_materials);
        for a in &particles.materials {
            for b in &particles.materials {
                let rules = if a.name == b.name {
                    PairRules::of(a)
                } else {
                    self.unlike_pair_rules(&pair_rules, a, b)?
                };
                sphere_pairs.push(PairMaterial::between(a, b, rules));
            }
        }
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
                Some(name) => self
                    .material_named(&format!("{key}.material"), &materials, name)?
                    .clone(),
                None if n_materials == 1 => particles.materials[0].clone(),
                None => {
                    return Err(self.err(
                        &format!("{key}.material"),
                        "the spheres are of several materials, so a wall has no default",
                        "name the wall's material",
                    ))
                }
            };
            // The wall's rules govern its contacts, unless a
            // [[material_pairs]] entry names it with the sphere's material.
            let pairs = particles
                .materials
                .iter()
                .map(|m| {
                    let rules = pair_rules
                        .iter()
                        .find(|(names, _)| names_pair(names, &m.name, &material.name))
                        .map_or(PairRules::of(&material), |(_, r)| *r);
                    PairMaterial::between(m, &material, rules)
                })
                .collect::<Vec<_>>();
            for geometry in self.wall_geometry(&format!("{key}.shape"), &w.shape, &domain)? {
                walls.push(Wall {
                    name: w.name.clone(),
                    geometry,
                    material: material.clone(),
                    pairs: pairs.clone(),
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
        self.initial_wall_overlaps(&particles, &walls)?;
        let spheres = &particles.spheres;
        self.grid_fits(&domain, spheres)?;

        let min_radius = spheres
            .iter()
            .map(|s| s.radius_m)
            .fold(f64::INFINITY, f64::min);
        // The shortest of the materials' Rayleigh times, each at its own
        // smallest sphere.
        let rayleigh = particles
            .materials
            .iter()
            .enumerate()
            .map(|(k, m)| {
                let smallest = spheres
                    .iter()
                    .zip(&particles.material_of)
                    .filter(|(_, &of)| of as usize == k)
                    .map(|(s, _)| s.radius_m)
                    .fold(f64::INFINITY, f64::min);
                rayleigh_time_s(
                    smallest,
                    m.density_kg_m3,
                    m.youngs_modulus_pa,
                    m.poisson_ratio,
                )
            })
            .fold(f64::INFINITY, f64::min);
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
            particle_materials: particles.materials,
            sphere_materials: particles.material_of,
            sphere_pairs,
            spheres: particles.spheres,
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
}

/// Whether `names` are the two materials `a` and `b`, in either order.
fn names_pair(names: &[String; 2], a: &str, b: &str) -> bool {
    (names[0] == a && names[1] == b) || (names[0] == b && names[1] == a)
}

impl Validator<'_> {
    /// The `[[material_pairs]]` entries, checked: two different defined
    /// materials, at least one of them a particle material and each of a
    /// sphere or a wall (`wall_materials`: those the walls name), each pair
    /// once, restitution in [0, 1] and friction >= 0. An entry no contact
    /// uses is refused: it is most likely a misspelt or forgotten one.
    fn material_pairs(
        &self,
        specs: &[MaterialPairSpec],
        materials: &[Material],
        particles: &particles::Particles,
        wall_materials: &[&str],
    ) -> Result<Vec<([String; 2], PairRules)>, InputError> {
        let mut out: Vec<([String; 2], PairRules)> = Vec::new();
        for (k, p) in specs.iter().enumerate() {
            let key = |name: &str| format!("material_pairs[{k}].{name}");
            for name in &p.materials {
                self.material_named(&key("materials"), materials, name)?;
            }
            let [a, b] = &p.materials;
            if a == b {
                return Err(self.err(
                    &key("materials"),
                    format!("names {a:?} twice: a material's own restitution and friction govern its contacts"),
                    "name two different materials (or change the material's own values)",
                ));
            }
            if !particles
                .materials
                .iter()
                .any(|m| m.name == *a || m.name == *b)
            {
                return Err(self.err(
                    &key("materials"),
                    format!("no sphere is of {a:?} or {b:?}, so no contact uses this pair"),
                    "name a material of the spheres, or remove the entry",
                ));
            }
            let used = |name: &str| {
                particles.materials.iter().any(|m| m.name == name) || wall_materials.contains(&name)
            };
            if let Some(unused) = [a, b].into_iter().find(|n| !used(n)) {
                return Err(self.err(
                    &key("materials"),
                    format!("no sphere or wall is of {unused:?}, so no contact uses this pair"),
                    "name the material of a sphere group or a wall, or remove the entry",
                ));
            }
            if let Some(other) = out.iter().position(|(names, _)| names_pair(names, a, b)) {
                return Err(self.err(
                    &key("materials"),
                    format!("material_pairs[{other}] already sets the pair {a:?}, {b:?}"),
                    "give each pair of materials one entry",
                ));
            }
            let restitution = self.finite(&key("restitution"), p.restitution)?;
            if !(0.0..=1.0).contains(&restitution) {
                return Err(self.err(
                    &key("restitution"),
                    format!("{restitution} is outside [0, 1]"),
                    "give a restitution coefficient in [0, 1]",
                ));
            }
            let friction = self.non_negative(&key("friction"), p.friction)?;
            out.push((
                p.materials.clone(),
                PairRules {
                    restitution,
                    friction,
                },
            ));
        }
        Ok(out)
    }

    /// The rules of two different particle materials: their
    /// `[[material_pairs]]` entry, else their common restitution and
    /// friction; two materials that differ in either need an entry (as
    /// LIGGGHTS needs the whole table, talus guesses no mixing rule).
    fn unlike_pair_rules(
        &self,
        rules: &[([String; 2], PairRules)],
        a: &Material,
        b: &Material,
    ) -> Result<PairRules, InputError> {
        if let Some((_, r)) = rules
            .iter()
            .find(|(names, _)| names_pair(names, &a.name, &b.name))
        {
            return Ok(*r);
        }
        if PairRules::of(a) == PairRules::of(b) {
            return Ok(PairRules::of(a));
        }
        Err(self.err(
            "material_pairs",
            format!(
                "spheres of {:?} (e = {}, μ = {}) and {:?} (e = {}, μ = {}) can touch, and no entry sets their contact's restitution and friction",
                a.name, a.restitution, a.friction, b.name, b.restitution, b.friction
            ),
            format!(
                "add [[material_pairs]] materials = [{:?}, {:?}], restitution = E, friction = MU",
                a.name, b.name
            ),
        ))
    }
}
