//! One impact of the contact suite: a sphere on a rigid plane, or two equal
//! spheres head-on, written as a scenario (so it is validated and run as
//! any other), run on a talus engine, and measured.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::physics::Vec3;
use crate::record::RunRecord;
use crate::scenario::{LoadOptions, Scenario};

/// talus's tangential laws (`run.model.tangential`), in the order the
/// tests run them.
pub const LAWS: [&str; 2] = ["liggghts", "coulomb"];

/// A sphere material of the benchmark (E, ν, ρ).
#[derive(Debug, Clone, Copy)]
pub struct Solid {
    pub name: &'static str,
    pub youngs_modulus_pa: f64,
    pub poisson_ratio: f64,
    pub density_kg_m3: f64,
}

pub const fn solid(
    name: &'static str,
    youngs_modulus_pa: f64,
    poisson_ratio: f64,
    density_kg_m3: f64,
) -> Solid {
    Solid {
        name,
        youngs_modulus_pa,
        poisson_ratio,
        density_kg_m3,
    }
}

/// The step is a 500th of Hertz's contact time; the run lasts 1500 steps.
const STEPS_PER_CONTACT_TIME: u64 = 500;
const STEPS: u64 = 1500;

/// The rigid plane's Young's modulus over the sphere's: E* and G* are the
/// rigid plane's to 1e-6 (the error this brings to every quantity is below
/// 1e-6, far inside the suite's tolerances).
pub const RIGID_STIFFNESS_RATIO: f64 = 1e6;

#[derive(Debug, Clone, Copy)]
pub enum Target {
    /// The plane z = 0; the sphere starts touching it.
    RigidPlane,
    /// A second sphere, mirrored through the origin (velocity and spin
    /// reversed); they start touching.
    MirroredSphere,
    /// A second sphere of its own material and radius, at rest below the
    /// origin; they start touching (test 8: one far larger and denser).
    Sphere { solid: Solid, radius_m: f64 },
}

#[derive(Debug, Clone)]
pub struct Impact {
    pub solid: Solid,
    pub radius_m: f64,
    pub restitution: f64,
    pub friction: f64,
    pub target: Target,
    /// The (upper) sphere's velocity and spin; the contact normal is z.
    pub velocity_m_s: Vec3,
    pub spin_rad_s: Vec3,
    /// The tangential law (`run.model.tangential`).
    pub tangential: &'static str,
}

/// What an impact did to the upper sphere.
#[derive(Debug, Clone, Copy)]
pub struct Outcome {
    pub contact_time_s: f64,
    pub max_overlap_m: f64,
    /// The largest contact force on the upper sphere, m |Δv| / Δt between
    /// consecutive steps (its trajectory is sampled every step): measured,
    /// not derived from the overlap.
    pub max_force_n: f64,
    pub velocity_m_s: Vec3,
    pub spin_rad_s: Vec3,
}

impl Outcome {
    /// What a reference code that cannot express an impact "measured":
    /// NaN, which every quantity derived from it carries to the gate.
    pub fn not_run() -> Outcome {
        let nan = Vec3::repeat(f64::NAN);
        Outcome {
            contact_time_s: f64::NAN,
            max_overlap_m: f64::NAN,
            max_force_n: f64::NAN,
            velocity_m_s: nan,
            spin_rad_s: nan,
        }
    }
}

fn mass_kg(solid: &Solid, radius_m: f64) -> f64 {
    solid.density_kg_m3 * 4.0 / 3.0 * std::f64::consts::PI * radius_m.powi(3)
}

impl Impact {
    pub fn mass_kg(&self) -> f64 {
        mass_kg(&self.solid, self.radius_m)
    }

    /// E*, R*, m* of the contact.
    pub fn effective(&self) -> (f64, f64, f64) {
        let compliance = |s: &Solid| (1.0 - s.poisson_ratio.powi(2)) / s.youngs_modulus_pa;
        let one = compliance(&self.solid);
        match self.target {
            Target::RigidPlane => (
                1.0 / (one + one / RIGID_STIFFNESS_RATIO),
                self.radius_m,
                self.mass_kg(),
            ),
            Target::MirroredSphere => {
                (1.0 / (2.0 * one), self.radius_m / 2.0, self.mass_kg() / 2.0)
            }
            Target::Sphere { solid, radius_m } => {
                let (m1, m2) = (self.mass_kg(), mass_kg(&solid, radius_m));
                (
                    1.0 / (one + compliance(&solid)),
                    self.radius_m * radius_m / (self.radius_m + radius_m),
                    m1 * m2 / (m1 + m2),
                )
            }
        }
    }

    /// The normal closing speed of the contact.
    pub fn normal_speed_m_s(&self) -> f64 {
        match self.target {
            Target::RigidPlane | Target::Sphere { .. } => -self.velocity_m_s.z,
            Target::MirroredSphere => -2.0 * self.velocity_m_s.z,
        }
    }

    /// Hertz's contact time of the elastic impact, which sets the step and
    /// the duration.
    pub fn hertz_contact_time_s(&self) -> f64 {
        let (e_star, r_star, m_star) = self.effective();
        let v = self.normal_speed_m_s();
        2.868 * (m_star * m_star / (r_star * e_star * e_star * v)).powf(0.2)
    }

    /// The scenario text and its spheres file. The step is a 500th of
    /// Hertz's contact time (the damped contacts last longer, at most
    /// 1.5 times at e = 0.5); the run lasts 3 contact times, and the state
    /// is sampled every step so the contact time is resolved to one step.
    fn files(&self) -> (String, String) {
        let t_c = self.hertz_contact_time_s();
        let dt = t_c / STEPS_PER_CONTACT_TIME as f64;
        let steps = STEPS;
        let r = self.radius_m;
        let (v, w) = (self.velocity_m_s, self.spin_rad_s);
        let mut spheres = String::from(
            "id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s,wx_rad_s,wy_rad_s,wz_rad_s,material\n",
        );
        let _ = writeln!(
            spheres,
            "0,0,0,{r:e},{r:e},{:e},{:e},{:e},{:e},{:e},{:e},sphere",
            v.x, v.y, v.z, w.x, w.y, w.z
        );
        // The domain holds both spheres and whatever they travel in 3 t_c.
        let reach = 4.0 * r + 4.0 * (v.norm() + w.norm() * r) * steps as f64 * dt;
        let mut walls = String::new();
        let z_min = match self.target {
            Target::RigidPlane => {
                walls = "[[walls]]\nname = \"plane\"\nmaterial = \"rigid\"\n[walls.shape]\nkind = \"plane\"\npoint_m = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n".into();
                -r
            }
            Target::MirroredSphere => {
                let _ = writeln!(
                    spheres,
                    "1,0,0,{:e},{r:e},{:e},{:e},{:e},{:e},{:e},{:e},sphere",
                    -r, -v.x, -v.y, -v.z, -w.x, -w.y, -w.z
                );
                -reach
            }
            Target::Sphere { radius_m, .. } => {
                let _ = writeln!(
                    spheres,
                    "1,0,0,{:e},{radius_m:e},0,0,0,0,0,0,target",
                    -radius_m
                );
                -2.0 * radius_m - reach
            }
        };
        let s = &self.solid;
        let material = |name: &str, s: &Solid, e: f64| {
            format!(
                "[materials.{name}]\ndensity_kg_m3 = {:e}\nyoungs_modulus_pa = {e:e}\npoisson_ratio = {}\nrestitution = {}\nfriction = {}\n",
                s.density_kg_m3, s.poisson_ratio, self.restitution, self.friction
            )
        };
        // The second sphere's material (test 8), with the same restitution
        // and friction, so their pair needs no entry of its own.
        let target = match self.target {
            Target::Sphere { solid, .. } => material("target", &solid, solid.youngs_modulus_pa),
            _ => String::new(),
        };
        let text = format!(
            "name = \"{name}\"\ngravity_m_s2 = [0.0, 0.0, 0.0]\n[domain]\nmin_m = [{lo:e}, {lo:e}, {z_min:e}]\nmax_m = [{reach:e}, {reach:e}, {reach:e}]\n{sphere}{rigid}{target}[particles]\nmaterial = \"sphere\"\nfile = \"spheres.csv\"\n{walls}[run]\ndt_s = {dt:e}\nduration_s = {duration:e}\n[run.model]\nkind = \"hertz-mindlin\"\ntangential = \"{tangential}\"\n[output]\nsample_interval_s = {dt:e}\ntrajectory_ids = [0]\n",
            name = s.name,
            lo = -reach,
            sphere = material("sphere", s, s.youngs_modulus_pa),
            rigid = material("rigid", s, s.youngs_modulus_pa * RIGID_STIFFNESS_RATIO),
            duration = steps as f64 * dt,
            tangential = self.tangential,
        );
        (text, spheres)
    }

    /// The impact's identity in a reference code's stored outcomes: every
    /// parameter of its scenario but the tangential law (a reference code
    /// has its own), floats written exactly.
    pub fn key(&self) -> String {
        let target = match self.target {
            Target::RigidPlane => "rigid-plane".to_string(),
            Target::MirroredSphere => "mirrored-sphere".to_string(),
            Target::Sphere { solid, radius_m } => format!(
                "sphere:{}:{:e}:{:e}:{:e}:{radius_m:e}",
                solid.name, solid.youngs_modulus_pa, solid.poisson_ratio, solid.density_kg_m3
            ),
        };
        let (s, v, w) = (&self.solid, self.velocity_m_s, self.spin_rad_s);
        format!(
            "{}:{:e}:{:e}:{:e} r={:e} e={:e} mu={:e} on={target} v=({:e},{:e},{:e}) w=({:e},{:e},{:e}) steps={STEPS}/{STEPS_PER_CONTACT_TIME}",
            s.name, s.youngs_modulus_pa, s.poisson_ratio, s.density_kg_m3,
            self.radius_m, self.restitution, self.friction, v.x, v.y, v.z, w.x, w.y, w.z
        )
    }

    /// Writes the scenario into `dir` and loads it (validated as any
    /// scenario).
    pub fn scenario_in(&self, dir: &Path) -> Result<Scenario> {
        let (text, spheres) = self.files();
        let path = dir.join("scenario.toml");
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
        let csv = dir.join("spheres.csv");
        std::fs::write(&csv, spheres).map_err(|e| Error::io(&csv, e))?;
        Ok(Scenario::load(&path, LoadOptions::default())?)
    }

    /// What the run of this impact's scenario (by any engine or code) did
    /// to the upper sphere.
    pub fn outcome(&self, scenario: &Scenario, record: &RunRecord) -> Result<Outcome> {
        let (_, r_star, _) = self.effective();
        let in_contact = record
            .samples
            .iter()
            .filter(|s| s.n_contacts + s.n_wall_contacts > 0)
            .count();
        let max_overlap_rel = record
            .samples
            .iter()
            .map(|s| s.overlap_max_rel)
            .fold(0.0, f64::max);
        let (_, upper) = record
            .final_state
            .spheres
            .iter()
            .find(|(id, _)| *id == 0)
            .ok_or_else(|| Error::Simulation {
                time_s: scenario.run.steps as f64 * scenario.run.dt_s,
                message: "the impacting sphere left the domain".into(),
                fix: "a larger domain in validate::contact::impact".into(),
            })?;
        let mass = self.mass_kg();
        let max_force_n = record
            .trajectories
            .windows(2)
            .map(|w| {
                mass * (w[1].sphere.velocity_m_s - w[0].sphere.velocity_m_s).norm()
                    / (w[1].t_s - w[0].t_s)
            })
            .fold(0.0, f64::max);
        Ok(Outcome {
            contact_time_s: in_contact as f64 * scenario.run.dt_s,
            max_overlap_m: max_overlap_rel * r_star,
            max_force_n,
            velocity_m_s: upper.velocity_m_s,
            spin_rad_s: upper.angular_velocity_rad_s,
        })
    }
}
