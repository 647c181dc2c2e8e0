//! The reference codes, LIGGGHTS and YADE, reached only through files: an
//! exporter writes each code's input from the scenario (never a hand-kept
//! copy), the real binary runs it, and a parser turns its state dumps into
//! talus's own series, final state and trajectories. The series of a
//! reference is computed from the dumped states by the CPU engine's contact
//! detection (`CpuEngine::sample_of_state`), so every engine's numbers come
//! from one code.
//!
//! `plan` holds what both exporters share: the atom types of the materials
//! and the form each wall takes (an axis plane, a cylinder, or a mesh).

pub mod liggghts;
pub mod mesh;
pub mod reference;
pub mod script_text;
pub mod state;
pub mod yade;

use std::path::Path;

use crate::error::{Error, InputError, Result};
use crate::physics::material::Material;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;
use crate::scenario::{Model, Scenario};
use mesh::Triangle;

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Code {
    Liggghts,
    Yade,
}

impl Code {
    pub const ALL: [Code; 2] = [Code::Liggghts, Code::Yade];

    pub fn name(self) -> &'static str {
        match self {
            Code::Liggghts => "liggghts",
            Code::Yade => "yade",
        }
    }

    pub fn binary(self) -> &'static str {
        self.name()
    }

    /// The Debian package that provides the binary.
    pub fn package(self) -> &'static str {
        self.name()
    }
}

/// How one talus wall primitive is written for a reference code.
#[derive(Debug, Clone, PartialEq)]
pub enum WallForm {
    /// The plane `x[axis] = value`, solid from both sides (both codes' plane
    /// walls are two-sided; talus's half-space differs only for a sphere whose
    /// centre has crossed the plane, which no standard case comes near).
    AxisPlane {
        axis: usize,
        value_m: f64,
    },
    /// An infinite vertical cylinder (it spans the whole domain).
    ZCylinder {
        center_xy_m: [f64; 2],
        radius_m: f64,
    },
    Mesh(Vec<Triangle>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct PlannedWall {
    /// Index into `Scenario::walls`.
    pub index: usize,
    pub name: String,
    pub form: WallForm,
    /// 1-based material type (LIGGGHTS atom type; 1 is the spheres').
    pub material_type: usize,
    pub enabled_at_start: bool,
}

/// The switches of one event step.
#[derive(Debug, Clone, PartialEq)]
pub struct PlannedEvent {
    pub step: u64,
    /// (wall index, enabled).
    pub switches: Vec<(usize, bool)>,
}

/// What both exporters write, derived from the scenario.
#[derive(Debug, Clone)]
pub struct Plan {
    /// Type k + 1 is `materials[k]`; types 1..=n_particle_materials are the
    /// spheres' (a sphere of scenario material m is type m + 1).
    pub materials: Vec<Material>,
    pub n_particle_materials: usize,
    /// (restitution, friction) of types a, b at [(a − 1) × n + (b − 1)].
    pair_rules: Vec<(f64, f64)>,
    pub walls: Vec<PlannedWall>,
    pub events: Vec<PlannedEvent>,
    /// Steps at which the state is dumped: every sample, the snapshots and
    /// the end.
    pub dump_every_steps: u64,
}

impl Plan {
    pub fn new(scenario: &Scenario, code: Code) -> Result<Plan> {
        let refuse = |key: &str, message: String, fix: &str| {
            Error::Input(InputError::key(&scenario.path, key, message, fix))
        };
        if let Model::Relaxation { .. } = scenario.run.model {
            return Err(refuse(
                "run.model.kind",
                format!("{} has no relaxation model to compare with", code.name()),
                "export a hertz-mindlin or hooke scenario",
            ));
        }
        if scenario.run.tangential != TangentialLaw::Liggghts {
            return Err(refuse(
                "run.model.tangential",
                format!(
                    "{} has no `{}` tangential law (one that bounds spring and dashpot together by μ max(Fn, 0))",
                    code.name(),
                    scenario.run.tangential.name()
                ),
                "export with run.model.tangential = \"liggghts\" (the default)",
            ));
        }
        let every = scenario.output.sample_every_steps;
        for &s in scenario
            .output
            .snapshot_steps
            .iter()
            .chain([&scenario.run.steps])
        {
            if s % every != 0 {
                return Err(refuse(
                    "output.snapshot_times_s",
                    format!(
                        "step {s} (a snapshot or the end) is not a multiple of the sample interval ({every} steps); the reference codes dump at a fixed interval"
                    ),
                    "make snapshot times and the duration multiples of output.sample_interval_s",
                ));
            }
        }
        // Types 1..=n are the particle materials, then the walls' others.
        let mut materials = scenario.particle_materials.clone();
        let n_particle = materials.len();
        let mut walls = Vec::new();
        for (index, wall) in scenario.walls.iter().enumerate() {
            let material_type = match materials.iter().position(|m| m.name == wall.material.name) {
                Some(k) => k + 1,
                None => {
                    materials.push(wall.material.clone());
                    materials.len()
                }
            };
            let form = wall_form(scenario, &wall.geometry).ok_or_else(|| {
                refuse(
                    &format!("walls (`{}`)", wall.name),
                    "a plane whose normal is not along x, y or z has no export".to_string(),
                    "use an axis-aligned plane, or a box",
                )
            })?;
            if let WallForm::Mesh(triangles) = &form {
                let angle = mesh::smallest_angle_deg(triangles);
                if angle < mesh::MIN_ELEMENT_ANGLE_DEG {
                    return Err(refuse(
                        &format!("walls (`{}`)", script_text::comment(&wall.name)),
                        format!(
                            "its mesh has an element angle of {angle:.3}°, below the {}° {} can mesh (a hole or cone edge nearly touching the domain's side, or a sliver of a surface)",
                            mesh::MIN_ELEMENT_ANGLE_DEG,
                            code.name()
                        ),
                        "leave more room between the hole (or cone) and the domain's sides",
                    ));
                }
            }
            walls.push(PlannedWall {
                index,
                name: wall.name.clone(),
                form,
                material_type,
                enabled_at_start: wall.enabled,
            });
        }
        let mut events: Vec<PlannedEvent> = Vec::new();
        for e in &scenario.events {
            let switches = e.wall_indices.iter().map(|&w| (w, e.enabled));
            match events.last_mut() {
                Some(last) if last.step == e.step => last.switches.extend(switches),
                _ => events.push(PlannedEvent {
                    step: e.step,
                    switches: switches.collect(),
                }),
            }
        }
        // talus runs e down to 0; the reference codes do not.
        let lowest = match code {
            Code::Liggghts => (
                0.05,
                "LIGGGHTS refuses a coefficient of restitution at or below 0.05",
                "(0.05, 1]",
            ),
            Code::Yade => (
                0.0,
                "YADE's Hertz-Mindlin takes ln(en), which e = 0 makes infinite",
                "(0, 1]",
            ),
        };
        // The rules of every pair of types, as talus: two particle materials
        // by the scenario's sphere pairs, a particle material and a wall's
        // by that wall's pairs. Two wall types never touch; they get the
        // later type's own rules (LIGGGHTS wants the whole table), or e = 1
        // where the code would refuse its own restitution: a wall material
        // whose every contact a [[material_pairs]] entry sets may have any.
        let n_types = materials.len();
        let mut pair_rules = vec![(0.0, 0.0); n_types * n_types];
        for a in 0..n_types {
            for b in 0..n_types {
                let m = &materials[a.max(b)];
                let e = if m.restitution > lowest.0 {
                    m.restitution
                } else {
                    1.0
                };
                pair_rules[a * n_types + b] = (e, m.friction);
            }
        }
        for (planned, wall) in walls.iter().zip(&scenario.walls) {
            let w = planned.material_type - 1;
            for (p, pair) in wall.pairs.iter().enumerate() {
                pair_rules[p * n_types + w] = (pair.restitution, pair.friction);
                pair_rules[w * n_types + p] = (pair.restitution, pair.friction);
            }
        }
        for a in 0..n_particle {
            for b in 0..n_particle {
                let pair = scenario.sphere_pair(a, b);
                pair_rules[a * n_types + b] = (pair.restitution, pair.friction);
            }
        }
        // Every contact's restitution must be one the code takes.
        let refused = (0..n_types * n_types).find(|&k| pair_rules[k].0 <= lowest.0);
        if let Some(k) = refused {
            let (a, b) = (k / n_types, k % n_types);
            let e = pair_rules[k].0;
            let fix = format!(
                "give a restitution in {} to compare with {}",
                lowest.2,
                code.name()
            );
            let name = |t: usize| script_text::comment(&materials[t].name);
            return Err(if a == b {
                refuse(
                    &format!("materials.{}.restitution", name(a)),
                    format!("{}: {e} cannot be exported", lowest.1),
                    &fix,
                )
            } else {
                refuse(
                    "material_pairs",
                    format!(
                        "{}: the contact of {} and {} has restitution {e}, which cannot be exported",
                        lowest.1,
                        name(a.min(b)),
                        name(a.max(b))
                    ),
                    &format!(
                        "{fix} (their [[material_pairs]] entry, or the wall material's own)"
                    ),
                )
            });
        }
        Ok(Plan {
            materials,
            n_particle_materials: n_particle,
            pair_rules,
            walls,
            events,
            dump_every_steps: every,
        })
    }

    /// Restitution and friction of a contact between material types `a` and
    /// `b` (1-based), as talus: the sphere pair's for two particle
    /// materials, the wall's (or their `[[material_pairs]]` entry) for a
    /// sphere–wall contact.
    pub fn pair_rules(&self, a: usize, b: usize) -> (f64, f64) {
        self.pair_rules[(a - 1) * self.materials.len() + (b - 1)]
    }
}

fn wall_form(scenario: &Scenario, geometry: &WallGeometry) -> Option<WallForm> {
    let domain = &scenario.domain;
    Some(match *geometry {
        WallGeometry::HalfSpace { point_m, normal } => {
            let axis = (0..3).find(|&a| normal[a].abs() == 1.0)?;
            WallForm::AxisPlane {
                axis,
                value_m: point_m[axis],
            }
        }
        WallGeometry::HoledPlate { center_m, hole } => WallForm::Mesh(mesh::holed_plate(
            center_m,
            hole,
            [domain.min_m.x, domain.min_m.y],
            [domain.max_m.x, domain.max_m.y],
        )),
        WallGeometry::Revolution(r) => {
            let spans = r.z_bottom_m <= domain.min_m.z && r.z_top_m >= domain.max_m.z;
            if r.is_cylinder() && spans {
                WallForm::ZCylinder {
                    center_xy_m: r.center_xy_m,
                    radius_m: r.radius_bottom_m,
                }
            } else {
                WallForm::Mesh(mesh::revolution(&r))
            }
        }
    })
}

/// Creates `dir` if needed and writes each (name, contents) into it
/// atomically. Exporters make every file first, so an export refused on a
/// scenario's content creates no folder.
pub fn write_files(dir: &Path, files: &[(String, Vec<u8>)]) -> Result<()> {
    std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    for (name, bytes) in files {
        crate::io::write_atomically(&dir.join(name), |w| std::io::Write::write_all(w, bytes))?;
    }
    Ok(())
}

/// A float literal both Python and LIGGGHTS read back exactly.
pub(crate) fn num(v: f64) -> String {
    format!("{v:e}")
}

pub(crate) fn vec_literal(v: &Vec3) -> String {
    format!("({}, {}, {})", num(v.x), num(v.y), num(v.z))
}

/// A reference scenario, for the exporters' unit tests.
#[cfg(test)]
pub(crate) fn reference_scenario(case: &str) -> Scenario {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("reference")
        .join(case)
        .join("scenario.toml");
    Scenario::load(&path, crate::scenario::LoadOptions::default()).unwrap()
}
