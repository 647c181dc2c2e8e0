//! The reference engine: f64, written for clarity, parallel over spheres with
//! rayon. Each listed pair is evaluated once, into a load kept with the pair,
//! and every sphere then sums its pairs' loads (`forces`), so no two threads
//! write the same memory and the result does not depend on the thread
//! count. The GPU engine mirrors the other passes kernel by kernel; its
//! force kernel evaluates each pair from both spheres (a GPU thread per
//! sphere, no second pass), which the CPU did too until a dense bed's
//! profile showed the contact law twice was half its time.
//!
//! A DEM step is two passes over the spheres: `kick_and_drift` (the last
//! step's second half kick, this step's first, drift, escape and skin
//! tests) and `compute_loads` (forces from the Verlet list); the second
//! half kick waits for the next step's pass, or for whatever reads the
//! velocities first (`settle`). The list is rebuilt only when a sphere has
//! moved half the skin, and the spheres are re-sorted into cell order
//! (`order`) at every fourth build. Where speed needed more than the plain
//! form (profiled on the pour at 8 000 and 64 000 spheres), the comment at
//! that place says what it bought.
//!
//! This file holds the engine's state, its construction and the `Engine`
//! impl; the passes are in `forces`, `integrate` and `relaxation`, the
//! memory estimate in `memory`, what tests read back in `readback`.

mod forces;
pub mod grid;
pub mod history;
mod integrate;
mod memory;
pub mod neighbours;
mod order;
mod readback;
mod relaxation;
mod state;

use self::forces::PairLoads;
use self::history::KeptContacts;
use self::memory::check_memory;
use self::neighbours::NeighbourList;
use super::Engine;
use crate::error::Result;
use crate::physics::contact::Body;
use crate::physics::integrator::sphere_inertia_kg_m2;
use crate::physics::material::PairMaterial;
use crate::physics::sphere::Sphere;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;
use crate::record::Sample;
use crate::scenario::{Discharge, Domain, Model, Scenario};

/// Sphere state, one entry per slot (removed spheres stay, inactive). Slots
/// are kept in grid-cell order (see `order`); `id` names each slot's sphere.
#[derive(Debug, Clone)]
struct Spheres {
    position_m: Vec<Vec3>,
    velocity_m_s: Vec<Vec3>,
    angular_velocity_rad_s: Vec<Vec3>,
    radius_m: Vec<f64>,
    mass_kg: Vec<f64>,
    inv_mass: Vec<f64>,
    inv_inertia: Vec<f64>,
    /// Index into the scenario's particle materials.
    material: Vec<u8>,
    active: Vec<bool>,
    /// Position one step ago (the relaxation model's implicit velocity).
    previous_position_m: Vec<Vec3>,
    /// The scenario's id of the sphere in each slot.
    id: Vec<u32>,
}

impl Spheres {
    /// The listed partners of sphere i that are still active and overlap it
    /// (only positions and radii are read, so the full state of a partner
    /// is gathered only for contacts).
    fn touching<'a>(
        &'a self,
        i: usize,
        neighbours: &'a NeighbourList,
    ) -> impl Iterator<Item = usize> + 'a {
        let (x, r) = (self.position_m[i], self.radius_m[i]);
        neighbours
            .partners_of(i)
            .iter()
            .map(|&j| j as usize)
            .filter(move |&j| self.touches(&x, r, j))
    }

    /// Whether active sphere j overlaps a sphere of radius r at x.
    #[inline]
    fn touches(&self, x: &Vec3, r: f64, j: usize) -> bool {
        let reach = r + self.radius_m[j];
        (x - self.position_m[j]).norm_squared() < reach * reach && self.active[j]
    }

    #[inline]
    fn body(&self, i: usize) -> Body {
        Body {
            position_m: self.position_m[i],
            velocity_m_s: self.velocity_m_s[i],
            angular_velocity_rad_s: self.angular_velocity_rad_s[i],
            radius_m: self.radius_m[i],
            mass_kg: self.mass_kg[i],
        }
    }
}

/// What the contacts of one sphere add up to.
#[derive(Debug, Clone, Copy, Default)]
struct Tally {
    /// Half of each sphere–sphere contact's spring energy, all of a wall's.
    elastic_energy_j: f64,
    n_contacts: u32,
    n_wall_contacts: u32,
    overlap_max_rel: f64,
}

/// Force, torque and tally of one sphere.
#[derive(Debug, Clone, Copy, Default)]
struct Load {
    force_n: Vec3,
    torque_n_m: Vec3,
    tally: Tally,
}

pub struct CpuEngine {
    dt_s: f64,
    gravity_m_s2: Vec3,
    domain: Domain,
    model: Model,
    discharge: Option<Discharge>,
    /// Sphere–sphere contacts of materials a and b at [a * n + b].
    sphere_pairs: Vec<PairMaterial>,
    n_materials: usize,
    tangential: TangentialLaw,
    walls: Vec<WallGeometry>,
    /// Wall w's contact with a sphere of material m at [w * n_materials + m].
    wall_pairs: Vec<PairMaterial>,
    wall_enabled: Vec<bool>,
    spheres: Spheres,
    /// Inverse of `spheres.id`.
    slot_of_id: Vec<u32>,
    loads: Vec<Load>,
    neighbours: NeighbourList,
    /// The tangential spring of each listed pair, seen from its first
    /// sphere, advanced in place by the force pass (see `history`).
    pair_shear_m: Vec<Vec3>,
    /// What each listed pair's contact gave its spheres at the last force
    /// pass.
    pair_loads: PairLoads,
    /// The springs per sphere while the list is out of date (after a
    /// re-sort, before the next build): what the next build starts from.
    kept: Option<KeptContacts>,
    /// `run.max_contacts_per_particle`: more contacts on one sphere stop
    /// the run, as they do on the GPU (whose history has that many slots).
    max_contacts: usize,
    /// `walls.len()` slots per sphere (at least one, to keep chunking
    /// simple), each read and written only by its sphere, so kept in place;
    /// slot w holds a spring only while bit w of `wall_touching` is set.
    wall_shear_m: Vec<Vec3>,
    wall_touching: Vec<u64>,
    step_index: u64,
    removed_discharged_kg: f64,
    n_lost: u64,
    /// The last step's second half kick is still to be applied (see
    /// `settle`).
    half_kick_pending: bool,
}

impl CpuEngine {
    /// An engine for the scenario, refused if its tables would not fit in
    /// the memory available now.
    pub fn new(scenario: &Scenario) -> Result<Self> {
        check_memory(scenario)?;
        Self::build(scenario)
    }

    fn build(scenario: &Scenario) -> Result<Self> {
        let n = scenario.spheres.len();
        let mass_kg: Vec<f64> = (0..n).map(|id| scenario.mass_kg(id)).collect();
        let spheres = Spheres {
            position_m: scenario.spheres.iter().map(|s| s.position_m).collect(),
            velocity_m_s: scenario.spheres.iter().map(|s| s.velocity_m_s).collect(),
            angular_velocity_rad_s: scenario
                .spheres
                .iter()
                .map(|s| s.angular_velocity_rad_s)
                .collect(),
            radius_m: scenario.spheres.iter().map(|s| s.radius_m).collect(),
            inv_mass: mass_kg.iter().map(|m| 1.0 / m).collect(),
            inv_inertia: scenario
                .spheres
                .iter()
                .zip(&mass_kg)
                .map(|(s, &m)| 1.0 / sphere_inertia_kg_m2(m, s.radius_m))
                .collect(),
            mass_kg,
            material: scenario.sphere_materials.clone(),
            active: vec![true; n],
            previous_position_m: scenario
                .spheres
                .iter()
                .map(|s| s.position_m - scenario.run.dt_s * s.velocity_m_s)
                .collect(),
            id: (0..n as u32).collect(),
        };
        let wall_slots = scenario.walls.len().max(1);
        let mut engine = CpuEngine {
            dt_s: scenario.run.dt_s,
            gravity_m_s2: scenario.gravity_m_s2,
            domain: scenario.domain,
            model: scenario.run.model,
            discharge: scenario.discharge,
            sphere_pairs: scenario.sphere_pairs.clone(),
            n_materials: scenario.particle_materials.len(),
            tangential: scenario.run.tangential,
            walls: scenario.walls.iter().map(|w| w.geometry).collect(),
            wall_pairs: scenario
                .walls
                .iter()
                .flat_map(|w| w.pairs.iter().copied())
                .collect(),
            wall_enabled: scenario.walls.iter().map(|w| w.enabled).collect(),
            spheres,
            slot_of_id: (0..n as u32).collect(),
            loads: vec![Load::default(); n],
            neighbours: NeighbourList::new(
                scenario.run.grid,
                &scenario.domain,
                scenario.max_radius_m(),
                scenario.run.neighbour_skin_m,
                n,
                &scenario
                    .walls
                    .iter()
                    .map(|w| w.geometry)
                    .collect::<Vec<_>>(),
            ),
            pair_shear_m: Vec::new(),
            pair_loads: PairLoads::default(),
            kept: None,
            max_contacts: scenario.run.max_contacts_per_particle,
            wall_shear_m: vec![Vec3::zeros(); n * wall_slots],
            wall_touching: vec![0; n],
            step_index: 0,
            removed_discharged_kg: 0.0,
            n_lost: 0,
            half_kick_pending: false,
        };
        // Cell order from the start, not from the first rebuild (hundreds
        // of steps into a pour that starts at rest): in id order a force
        // pass took about three times as long (measured at 64 000 spheres).
        engine.sort_by_cell();
        engine.setup_loads()?;
        Ok(engine)
    }

    /// Setup: forces of the current state, no history advance (as LIGGGHTS).
    /// A pending half kick is applied first: it belongs to the old forces.
    fn setup_loads(&mut self) -> Result<()> {
        self.settle();
        self.update_neighbours();
        match self.model {
            Model::Dem(law) => self.compute_loads(law, false),
            Model::Relaxation { .. } => {
                self.tally_overlaps();
                Ok(())
            }
        }
    }

    /// Rebuilds the neighbour list if it is not valid for the present
    /// positions any more.
    fn update_neighbours(&mut self) {
        let s = &self.spheres;
        if self.neighbours.needs_build(&s.position_m, &s.active) {
            self.rebuild_neighbours();
        }
    }

    /// Builds the neighbour list anew and carries each contact's spring
    /// over to the new list's pairs.
    fn rebuild_neighbours(&mut self) {
        let kept = self.take_kept_contacts();
        let s = &self.spheres;
        self.neighbours.build(&s.position_m, &s.radius_m, &s.active);
        kept.pair_springs(&self.neighbours, &mut self.pair_shear_m);
        (self.pair_loads).renew(&self.pair_shear_m, s.active.len());
    }

    /// The springs per sphere (see `history`), taken from the engine.
    fn take_kept_contacts(&mut self) -> KeptContacts {
        self.kept
            .take()
            .unwrap_or_else(|| KeptContacts::of_pairs(&self.neighbours, &self.pair_shear_m))
    }

    pub fn time_s(&self) -> f64 {
        self.step_index as f64 * self.dt_s
    }
}

/// Spheres per rayon work item in the per-sphere passes.
const BLOCK: usize = 256;

impl Engine for CpuEngine {
    fn name(&self) -> String {
        "cpu".to_string()
    }

    fn device(&self) -> String {
        format!("CPU, {} rayon threads", rayon::current_num_threads())
    }

    fn step(&mut self) -> Result<()> {
        match self.model {
            Model::Dem(law) => self.dem_step(law)?,
            Model::Relaxation {
                iterations,
                relaxation_factor,
            } => self.relaxation_step(iterations, relaxation_factor),
        }
        self.step_index += 1;
        Ok(())
    }

    fn set_wall_enabled(&mut self, wall: usize, enabled: bool) {
        self.wall_enabled[wall] = enabled;
    }

    fn save_state(&mut self) -> Result<crate::engine::checkpoint::EngineState> {
        self.settle();
        Ok(self.save())
    }

    fn restore_state(&mut self, state: &crate::engine::checkpoint::EngineState) -> Result<()> {
        // A checkpoint holds a settled state.
        self.half_kick_pending = false;
        self.restore(state)
    }

    fn sample(&mut self) -> Result<Sample> {
        self.settle();
        let s = &self.spheres;
        let mut sample = Sample {
            t_s: self.time_s(),
            discharged_kg: self.removed_discharged_kg,
            n_lost: self.n_lost,
            ..Sample::default()
        };
        let mut pair_contacts = 0u64;
        for i in (0..s.active.len()).filter(|&i| s.active[i]) {
            let m = s.mass_kg[i];
            sample.ke_trans_j += 0.5 * m * s.velocity_m_s[i].norm_squared();
            sample.ke_rot_j += 0.5 * s.angular_velocity_rad_s[i].norm_squared() / s.inv_inertia[i];
            sample.pe_grav_j -= m * self
                .gravity_m_s2
                .dot(&(s.position_m[i] - self.domain.min_m));
            let t = &self.loads[i].tally;
            sample.e_elastic_j += t.elastic_energy_j;
            pair_contacts += t.n_contacts as u64;
            sample.n_wall_contacts += t.n_wall_contacts as u64;
            sample.overlap_max_rel = sample.overlap_max_rel.max(t.overlap_max_rel);
            if self
                .discharge
                .is_some_and(|d| s.position_m[i].z < d.count_below_z_m)
            {
                sample.discharged_kg += m;
            }
            sample.n_spheres += 1;
        }
        sample.n_contacts = pair_contacts / 2;
        Ok(sample)
    }

    fn fastest_speed_m_s(&mut self) -> Result<f64> {
        self.settle();
        let s = &self.spheres;
        Ok((0..s.active.len())
            .filter(|&i| s.active[i])
            .map(|i| s.velocity_m_s[i].norm())
            // f64::max skips a NaN: a non-finite state shows in the sums.
            .fold(0.0, f64::max))
    }

    fn spheres(&mut self) -> Result<Vec<(usize, Sphere)>> {
        self.settle();
        let s = &self.spheres;
        Ok((0..s.active.len())
            .map(|id| (id, self.slot_of_id[id] as usize))
            .filter(|&(_, i)| s.active[i])
            .map(|(id, i)| {
                (
                    id,
                    Sphere {
                        position_m: s.position_m[i],
                        radius_m: s.radius_m[i],
                        velocity_m_s: s.velocity_m_s[i],
                        angular_velocity_rad_s: s.angular_velocity_rad_s[i],
                    },
                )
            })
            .collect())
    }
}

#[cfg(test)]
pub(super) mod tests {
    use std::path::Path;

    use crate::physics::Vec3;
    use crate::scenario::distribution::SeededRng;
    use crate::scenario::{LoadOptions, Scenario};

    /// The stored packing-small scenario.
    pub fn packing_small() -> Scenario {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("reference/packing-small/scenario.toml");
        Scenario::load(&path, LoadOptions::default()).unwrap()
    }

    /// packing-small with its spheres on a jittered lattice of touching
    /// spheres (sphere `ids[k]` at site k), moving and spinning: thousands
    /// of contacts at once, for tests of the passes.
    pub fn jittered_lattice(ids: &[u32], rng: &mut SeededRng) -> Scenario {
        let mut scenario = packing_small();
        for (k, &id) in ids.iter().enumerate() {
            let cell = Vec3::new((k % 10) as f64, (k / 10 % 10) as f64, (k / 100) as f64);
            let mut jitter = || 2e-4 * (rng.uniform() - 0.5);
            let sphere = &mut scenario.spheres[id as usize];
            sphere.position_m = Vec3::new(-0.0175, -0.0175, 0.003)
                + 3.9e-3 * cell
                + Vec3::new(jitter(), jitter(), jitter());
            sphere.velocity_m_s = Vec3::new(jitter(), jitter(), jitter()) * 1e3;
            sphere.angular_velocity_rad_s = Vec3::new(jitter(), jitter(), jitter()) * 1e5;
        }
        scenario
    }
}
