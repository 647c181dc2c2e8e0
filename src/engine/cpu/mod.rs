//! The reference engine: f64, written for clarity, parallel over spheres with
//! rayon. Every sphere computes its own force from its neighbours (each pair
//! is evaluated twice, once from each side) so no two threads write the same
//! memory and the result does not depend on the thread count. The GPU engine
//! mirrors this structure kernel by kernel.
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

pub mod grid;
pub mod history;
pub mod neighbours;
mod order;
mod state;

use rayon::prelude::*;

use self::grid::NeighbourGrid;
use self::history::ContactHistory;
use self::neighbours::NeighbourList;
use super::Engine;
use crate::error::{Error, Result};
use crate::physics::contact::{self, Body};
use crate::physics::integrator::{
    drift, half_kick, half_kick_increments, position_verlet, sphere_inertia_kg_m2,
};
use crate::physics::law::ContactLaw;
use crate::physics::material::PairMaterial;
use crate::physics::relaxation;
use crate::physics::sphere::Sphere;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;
use crate::record::Sample;
use crate::scenario::{
    escape, sphere_mass_kg, staying_box, stays, Discharge, Domain, Escape, Model, Scenario,
};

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

/// Everything a force evaluation reads.
struct ForceContext<'a> {
    spheres: &'a Spheres,
    neighbours: &'a NeighbourList,
    law: ContactLaw,
    sphere_pair: &'a PairMaterial,
    walls: &'a [WallGeometry],
    wall_pairs: &'a [PairMaterial],
    wall_enabled: &'a [bool],
    gravity_m_s2: Vec3,
    dt_s: f64,
    update_history: bool,
}

pub struct CpuEngine {
    dt_s: f64,
    gravity_m_s2: Vec3,
    domain: Domain,
    model: Model,
    discharge: Option<Discharge>,
    sphere_pair: PairMaterial,
    walls: Vec<WallGeometry>,
    wall_pairs: Vec<PairMaterial>,
    wall_enabled: Vec<bool>,
    spheres: Spheres,
    /// Inverse of `spheres.id`.
    slot_of_id: Vec<u32>,
    loads: Vec<Load>,
    neighbours: NeighbourList,
    /// Updated in place by the force pass (see `history`).
    history: ContactHistory,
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
        let density = scenario.particle_material.density_kg_m3;
        let mass_kg: Vec<f64> = scenario
            .spheres
            .iter()
            .map(|s| sphere_mass_kg(s.radius_m, density))
            .collect();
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
            active: vec![true; n],
            previous_position_m: scenario
                .spheres
                .iter()
                .map(|s| s.position_m - scenario.run.dt_s * s.velocity_m_s)
                .collect(),
            id: (0..n as u32).collect(),
        };
        let capacity = scenario.run.max_contacts_per_particle;
        let wall_slots = scenario.walls.len().max(1);
        let mut engine = CpuEngine {
            dt_s: scenario.run.dt_s,
            gravity_m_s2: scenario.gravity_m_s2,
            domain: scenario.domain,
            model: scenario.run.model,
            discharge: scenario.discharge,
            sphere_pair: scenario.sphere_pair,
            walls: scenario.walls.iter().map(|w| w.geometry).collect(),
            wall_pairs: scenario.walls.iter().map(|w| w.pair).collect(),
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
            history: ContactHistory::new(n, capacity),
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

    /// The `series.csv` row of a state another engine dumped (a reference
    /// code), so that every engine's series comes from this one code. Spheres
    /// absent from `present` were removed: discharged when the scenario has a
    /// removal plane, else lost. A dump holds no tangential springs, so
    /// `e_elastic_j` is the normal spring energy alone; contacts are the
    /// geometric overlaps of the dumped positions.
    pub fn sample_of_state(
        scenario: &Scenario,
        step: u64,
        present: &[(usize, Sphere)],
        walls_enabled: &[bool],
    ) -> Result<Sample> {
        let mut setup = scenario.clone();
        let mut seen = vec![false; setup.spheres.len()];
        for &(id, sphere) in present {
            setup.spheres[id] = sphere;
            seen[id] = true;
        }
        for (wall, &enabled) in setup.walls.iter_mut().zip(walls_enabled) {
            wall.enabled = enabled;
        }
        // Once per dumped sample: no memory check (a file read) each time.
        let mut engine = CpuEngine::build(&setup)?;
        for (id, _) in seen.iter().enumerate().filter(|(_, &seen)| !seen) {
            let i = engine.slot_of_id[id] as usize;
            engine.spheres.active[i] = false;
            if engine.discharge.is_some() {
                engine.removed_discharged_kg += engine.spheres.mass_kg[i];
            } else {
                engine.n_lost += 1;
            }
        }
        engine.remove_escaped();
        engine.setup_loads()?;
        engine.step_index = step;
        engine.sample()
    }

    /// Bytes the engine holds per sphere, for memory estimates.
    pub fn bytes_per_sphere(scenario: &Scenario) -> usize {
        // State (with id and slot), and one table at a time re-sorted.
        let state = std::mem::size_of::<Vec3>() * 4 + std::mem::size_of::<f64>() * 4 + 1 + 8;
        let load = std::mem::size_of::<Load>();
        let history = ContactHistory::bytes_per_sphere(scenario.run.max_contacts_per_particle);
        let walls = scenario.walls.len().max(1) * std::mem::size_of::<Vec3>() + 8;
        let grid = NeighbourGrid::bytes(scenario.run.grid, 1, 0);
        // The Verlet list's length depends on the state: 16 partners is a
        // dense bed with the default skin (a pour in free fall lists ~2).
        let list = NeighbourList::bytes_per_sphere(16);
        // A re-sort by cell (order.rs) copies one table at a time besides
        // its keys, order and inverse: at most the wall springs' rows or
        // the history's used slots, all of them in the worst case. (Left
        // out, the estimate fell 14 % below the peak allocated by building
        // the engine on a settled bed: tests/memory.rs.)
        let wall_rows = scenario.walls.len().max(1) * std::mem::size_of::<Vec3>();
        let history_rows = scenario.run.max_contacts_per_particle
            * (std::mem::size_of::<u32>() + std::mem::size_of::<Vec3>());
        let reorder = wall_rows.max(history_rows) + 3 * 4;
        state + load + history + walls + grid + list + reorder
    }

    /// Bytes the engine's tables take for the scenario: every sphere's rows
    /// and the neighbour grid's cell tables (for `check` and the memory check).
    pub fn memory_bytes(scenario: &Scenario) -> u64 {
        let per_sphere = Self::bytes_per_sphere(scenario) as u64;
        let cells = crate::scenario::cells::cell_count(
            &scenario.domain.min_m,
            &scenario.domain.max_m,
            2.0 * scenario.max_radius_m() + scenario.run.neighbour_skin_m,
        ) as u64;
        per_sphere
            .saturating_mul(scenario.spheres.len() as u64)
            .saturating_add(cells.saturating_mul(crate::scenario::cells::BYTES_PER_CELL))
    }

    fn update_neighbours(&mut self) {
        let s = &self.spheres;
        self.neighbours
            .update(&s.position_m, &s.radius_m, &s.active);
    }

    /// Neighbour-list builds so far and listed partners per sphere (for
    /// benchmarks).
    pub fn neighbour_stats(&self) -> (u64, f64) {
        (self.neighbours.builds(), self.neighbours.mean_partners())
    }

    pub fn time_s(&self) -> f64 {
        self.step_index as f64 * self.dt_s
    }

    fn context(&self, law: ContactLaw, update_history: bool) -> ForceContext<'_> {
        ForceContext {
            spheres: &self.spheres,
            neighbours: &self.neighbours,
            law,
            sphere_pair: &self.sphere_pair,
            walls: &self.walls,
            wall_pairs: &self.wall_pairs,
            wall_enabled: &self.wall_enabled,
            gravity_m_s2: self.gravity_m_s2,
            dt_s: self.dt_s,
            update_history,
        }
    }

    /// Forces on every sphere; advances the contact history in place.
    fn compute_loads(&mut self, law: ContactLaw, update_history: bool) -> Result<()> {
        let capacity = self.history.capacity;
        let wall_slots = self.walls.len().max(1);
        let mut loads = std::mem::take(&mut self.loads);
        let mut history = std::mem::replace(&mut self.history, ContactHistory::new(0, 0));
        let mut wall_shear = std::mem::take(&mut self.wall_shear_m);
        let mut wall_touching = std::mem::take(&mut self.wall_touching);
        let overflow = {
            let ctx = self.context(law, update_history);
            // Blocks of spheres per rayon item: per-item costs of the zipped
            // producers were a fifth of the pass with one sphere per item.
            let b = BLOCK;
            let rows = (
                history.count.par_chunks_mut(b),
                history.partners.par_chunks_mut(b * capacity),
                history.shear_m.par_chunks_mut(b * capacity),
                wall_shear.par_chunks_mut(b * wall_slots),
                wall_touching.par_chunks_mut(b),
            );
            (loads.par_chunks_mut(b), rows.into_par_iter())
                .into_par_iter()
                .enumerate()
                .map(|(block, (loads, history))| {
                    let (counts, partners, shear, wall_shear, touching) = history;
                    let mut worst = None;
                    let (mut next, mut busy) = (Vec::new(), Vec::new());
                    free_loads(&ctx, block * b, loads, counts, touching, &mut busy);
                    for &k in &busy {
                        let (i, load) = (block * b + k, &mut loads[k]);
                        let rows = HistoryRows {
                            count: &mut counts[k],
                            partners: &mut partners[k * capacity..(k + 1) * capacity],
                            shear_m: &mut shear[k * capacity..(k + 1) * capacity],
                            wall_shear_m: &mut wall_shear[k * wall_slots..(k + 1) * wall_slots],
                            wall_touching: &mut touching[k],
                        };
                        let needed = sphere_load(&ctx, i, load, rows, &mut next);
                        worst = most_contacts(worst, (needed > capacity).then_some((i, needed)));
                    }
                    worst
                })
                .reduce(|| None, most_contacts)
        };
        self.loads = loads;
        self.history = history;
        self.wall_shear_m = wall_shear;
        self.wall_touching = wall_touching;
        if let Some((i, needed)) = overflow {
            let id = self.spheres.id[i];
            return Err(Error::Simulation {
                time_s: self.time_s(),
                message: format!(
                    "up to {needed} contacts on one sphere (sphere {id}), more than the {capacity} history slots"
                ),
                fix: format!("raise run.max_contacts_per_particle to at least {needed}"),
            });
        }
        Ok(())
    }

    /// Removes spheres below the removal plane (discharged) or outside the
    /// domain (lost).
    fn remove_escaped(&mut self) {
        let s = &mut self.spheres;
        for i in 0..s.active.len() {
            if !s.active[i] {
                continue;
            }
            if let Some(how) = escape(&self.domain, self.discharge, &s.position_m[i]) {
                s.active[i] = false;
                s.velocity_m_s[i] = Vec3::zeros();
                s.angular_velocity_rad_s[i] = Vec3::zeros();
                self.loads[i] = Load::default();
                match how {
                    Escape::Discharged => self.removed_discharged_kg += s.mass_kg[i],
                    Escape::Lost => self.n_lost += 1,
                }
            }
        }
    }

    /// The last step's second half kick (when pending), this step's first
    /// half kick, and the drift of every sphere in one pass (each sphere
    /// reads and writes only its own state: one sweep over memory instead of
    /// five). Both half kicks use the same forces, the last step's: their
    /// increment is computed once and added twice, one kick after the
    /// other, so the arithmetic is that of a separate kick pass. Returns
    /// whether some active sphere left the domain or passed the removal
    /// plane, and whether some other moved past the neighbour list's half
    /// skin.
    fn kick_and_drift(&mut self) -> (bool, bool) {
        let dt = self.dt_s;
        let second_half = std::mem::take(&mut self.half_kick_pending);
        let (domain, discharge) = (&self.domain, self.discharge);
        let stay = staying_box(domain, discharge);
        let (built_at, half_skin_sq, unbuilt) = self.neighbours.half_skin_test();
        let s = &mut self.spheres;
        let b = BLOCK;
        let motion = (
            s.position_m.par_chunks_mut(b),
            s.velocity_m_s.par_chunks_mut(b),
            s.angular_velocity_rad_s.par_chunks_mut(b),
        );
        // Zipped slices, not indices (no bounds checks), and the escape test
        // only for spheres outside the staying box: 190 instructions a
        // sphere before, most of them those (callgrind, the pour at 8000).
        (motion.into_par_iter(), self.loads.par_chunks(b))
            .into_par_iter()
            .enumerate()
            .map(|(block, ((xs, vs, ws), loads))| {
                let slots = block * b..block * b + loads.len();
                let own = s.inv_mass[slots.clone()]
                    .iter()
                    .zip(&s.inv_inertia[slots.clone()])
                    .zip(&s.active[slots.clone()])
                    .zip(&built_at[slots]);
                let (mut escaped, mut outgrown) = (false, false);
                let motion = xs.iter_mut().zip(vs.iter_mut()).zip(ws.iter_mut());
                for (((x, v), w), (load, (((&inv_m, &inv_i), &active), x0))) in
                    motion.zip(loads.iter().zip(own))
                {
                    let (f, t) = (&load.force_n, &load.torque_n_m);
                    let (dv, dw) = half_kick_increments(f, t, inv_m, inv_i, dt);
                    if second_half {
                        (*v, *w) = (*v + dv, *w + dw);
                    }
                    (*v, *w) = (*v + dv, *w + dw);
                    drift(x, v, dt);
                    if !active {
                        continue;
                    }
                    let far = unbuilt | ((*x - x0).norm_squared() > half_skin_sq);
                    if stays(x, &stay) {
                        outgrown |= far;
                    } else if escape(domain, discharge, x).is_some() {
                        escaped = true;
                    } else {
                        outgrown |= far;
                    }
                }
                (escaped, outgrown)
            })
            .reduce(|| (false, false), |a, b| (a.0 || b.0, a.1 || b.1))
    }

    /// Applies the pending second half kick: the velocities are then those
    /// of the step's end. Everything that reads them calls this first; the
    /// next step would apply it in its own first pass (a separate kick pass
    /// over every sphere cost the pour at N = 64000 an eighth of a step).
    fn settle(&mut self) {
        if std::mem::take(&mut self.half_kick_pending) {
            self.kick();
        }
    }

    /// Second half kick with the new forces.
    fn kick(&mut self) {
        let dt = self.dt_s;
        let s = &mut self.spheres;
        let b = BLOCK;
        let motion = (
            s.velocity_m_s.par_chunks_mut(b),
            s.angular_velocity_rad_s.par_chunks_mut(b),
        );
        (motion.into_par_iter(), self.loads.par_chunks(b))
            .into_par_iter()
            .enumerate()
            .for_each(|(block, ((vs, ws), loads))| {
                for (k, load) in loads.iter().enumerate() {
                    let i = block * b + k;
                    let (inv_m, inv_i) = (s.inv_mass[i], s.inv_inertia[i]);
                    half_kick(
                        &mut vs[k],
                        &mut ws[k],
                        &load.force_n,
                        &load.torque_n_m,
                        inv_m,
                        inv_i,
                        dt,
                    );
                }
            });
    }

    fn dem_step(&mut self, law: ContactLaw) -> Result<()> {
        let (escaped, outgrown) = self.kick_and_drift();
        if escaped {
            self.remove_escaped();
        }
        if outgrown {
            // Between two sorts a sphere moves at most two skins (half of
            // one per build), with the default skin under a quarter of a
            // cell, so the cell order barely decays (LAMMPS, and LIGGGHTS
            // after it, sorts every 1000 steps by default: `atom_modify
            // sort`). Re-sorting at every build cost 6 %
            // more at N = 64 000, at every other build 3 % (2 threads,
            // three interleaved runs each). The build count is in a
            // checkpoint, so a resumed run sorts where it would have.
            if self.neighbours.builds().is_multiple_of(SORT_EVERY_BUILDS) {
                self.sort_by_cell();
            }
            let s = &self.spheres;
            self.neighbours.build(&s.position_m, &s.radius_m, &s.active);
        }
        self.compute_loads(law, true)?;
        self.half_kick_pending = true;
        Ok(())
    }

    fn relaxation_step(&mut self, iterations: u32, factor: f64) {
        let dt = self.dt_s;
        let g = self.gravity_m_s2;
        let s = &mut self.spheres;
        let start: Vec<Vec3> = s.position_m.clone();
        s.position_m
            .par_iter_mut()
            .zip(&s.previous_position_m)
            .zip(&s.active)
            .for_each(|((x, prev), &active)| {
                if active {
                    *x = position_verlet(x, prev, &g, dt);
                }
            });
        s.previous_position_m = start;
        self.remove_escaped();
        for _ in 0..iterations {
            self.update_neighbours();
            let corrections = self.relaxation_corrections();
            self.spheres
                .position_m
                .par_iter_mut()
                .zip(&corrections)
                .for_each(|(x, c)| *x += factor * c);
        }
        let s = &mut self.spheres;
        s.velocity_m_s
            .par_iter_mut()
            .zip(&s.position_m)
            .zip(&s.previous_position_m)
            .zip(&s.active)
            .for_each(|(((v, x), prev), &active)| {
                if active {
                    *v = (x - prev) / dt;
                }
            });
        self.remove_escaped();
        self.update_neighbours();
        self.tally_overlaps();
    }

    /// One Jacobi sweep: each sphere's displacement out of all its overlaps.
    fn relaxation_corrections(&self) -> Vec<Vec3> {
        let s = &self.spheres;
        (0..s.active.len())
            .into_par_iter()
            .map(|i| {
                let mut correction = Vec3::zeros();
                if !s.active[i] {
                    return correction;
                }
                let me = s.body(i);
                for j in s.touching(i, &self.neighbours) {
                    if let Some(c) = contact::sphere_sphere(&me, &s.body(j)) {
                        correction += relaxation::correction(
                            &c.normal,
                            c.overlap_m,
                            s.inv_mass[i],
                            s.inv_mass[j],
                        );
                    }
                }
                for (w, wall) in self.walls.iter().enumerate() {
                    if !self.wall_enabled[w] {
                        continue;
                    }
                    if let Some(p) = wall.proximity(&me.position_m, me.radius_m) {
                        correction += relaxation::correction(
                            &p.normal,
                            me.radius_m - p.distance_m,
                            s.inv_mass[i],
                            0.0,
                        );
                    }
                }
                correction
            })
            .collect()
    }

    /// Contact counts and overlaps without forces (relaxation model).
    fn tally_overlaps(&mut self) {
        let s = &self.spheres;
        let walls = &self.walls;
        let enabled = &self.wall_enabled;
        let neighbours = &self.neighbours;
        self.loads.par_iter_mut().enumerate().for_each(|(i, load)| {
            *load = Load::default();
            if !s.active[i] {
                return;
            }
            let me = s.body(i);
            let t = &mut load.tally;
            for j in s.touching(i, neighbours) {
                if let Some(c) = contact::sphere_sphere(&me, &s.body(j)) {
                    t.n_contacts += 1;
                    t.overlap_max_rel = t.overlap_max_rel.max(c.overlap_ratio());
                }
            }
            for (w, wall) in walls.iter().enumerate() {
                if enabled[w] {
                    if let Some(p) = wall.proximity(&me.position_m, me.radius_m) {
                        t.n_wall_contacts += 1;
                        let c = contact::sphere_wall(&me, p.normal, p.distance_m);
                        t.overlap_max_rel = t.overlap_max_rel.max(c.overlap_ratio());
                    }
                }
            }
        });
    }

    /// Sphere–sphere contacts as ids (i, j) with i < j, for tests of the
    /// grids.
    pub fn contact_pairs(&self) -> Vec<(usize, usize)> {
        let id = &self.spheres.id;
        let mut pairs = Vec::new();
        for slot in 0..id.len() {
            for &partner in self.history.row(slot).0 {
                let (i, j) = (id[slot] as usize, id[partner as usize] as usize);
                if i < j {
                    pairs.push((i, j));
                }
            }
        }
        pairs.sort_unstable();
        pairs
    }

    /// Sphere ids per grid cell of the last build, sorted (for tests).
    pub fn cell_contents(&self) -> Vec<Vec<u32>> {
        let mut cells = self.neighbours.cell_contents();
        for cell in &mut cells {
            cell.iter_mut()
                .for_each(|slot| *slot = self.spheres.id[*slot as usize]);
            cell.sort_unstable();
        }
        cells
    }

    /// Each sphere's contact partners and tangential displacements, sorted
    /// by partner (for tests of the GPU twin).
    pub fn history_by_id(&self) -> Vec<Vec<(u32, Vec3)>> {
        let id = &self.spheres.id;
        self.slot_of_id
            .iter()
            .map(|&slot| {
                let (partners, shear) = self.history.row(slot as usize);
                let mut row: Vec<(u32, Vec3)> = partners
                    .iter()
                    .map(|&p| id[p as usize])
                    .zip(shear.iter().copied())
                    .collect();
                row.sort_unstable_by_key(|(p, _)| *p);
                row
            })
            .collect()
    }

    /// Forces on every sphere, in id order (for tests).
    pub fn forces_n(&self) -> Vec<Vec3> {
        self.slot_of_id
            .iter()
            .map(|&slot| self.loads[slot as usize].force_n)
            .collect()
    }
}

/// List builds per re-sort of the spheres into cell order (see `dem_step`).
const SORT_EVERY_BUILDS: u64 = 4;

/// Spheres per rayon work item in the per-sphere passes.
const BLOCK: usize = 256;

/// Of two (slot, contacts needed) overflows, the one with the most contacts
/// (the earlier of a tie, with `a` before `b`): the same whatever the thread
/// count.
fn most_contacts(a: Option<(usize, usize)>, b: Option<(usize, usize)>) -> Option<(usize, usize)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.1 > x.1 { y } else { x }),
        (x, y) => x.or(y),
    }
}

/// Refuses a scenario whose tables would not fit in the memory available
/// now (Linux: MemAvailable), saying how many spheres would.
fn check_memory(scenario: &Scenario) -> Result<()> {
    let Some(available) = available_memory_bytes() else {
        return Ok(());
    };
    let per_sphere = CpuEngine::bytes_per_sphere(scenario) as u64;
    let needed = CpuEngine::memory_bytes(scenario);
    if needed > available {
        let spheres_bytes = per_sphere.saturating_mul(scenario.spheres.len() as u64);
        return Err(Error::Resources {
            message: format!(
                "the CPU engine needs about {:.1} GiB for {} spheres ({per_sphere} B each) and {:.1} GiB of grid cells, {:.1} GiB are available: about {} spheres fit",
                needed as f64 / (1u64 << 30) as f64,
                scenario.spheres.len(),
                needed.saturating_sub(spheres_bytes) as f64 / (1u64 << 30) as f64,
                available as f64 / (1u64 << 30) as f64,
                available.saturating_sub(needed - spheres_bytes) / per_sphere.max(1)
            ),
            fix: "use fewer spheres, or fewer contact slots (run.max_contacts_per_particle)".into(),
        });
    }
    Ok(())
}

fn available_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// Sphere i's rows of the contact history (its row of the sphere table and
/// its wall springs), updated in place.
struct HistoryRows<'a> {
    count: &'a mut u32,
    partners: &'a mut [u32],
    shear_m: &'a mut [Vec3],
    wall_shear_m: &'a mut [Vec3],
    wall_touching: &'a mut u64,
}

/// Gives each sphere of the block of slots from `first` that touches
/// nothing (no listed partner within reach, no enabled near wall) its load,
/// its weight (nothing if inactive), and what `sphere_load` would find: no
/// contact, so an empty history row and no wall spring. The others go to
/// `busy` (their places in the block), for `sphere_load`. Most spheres of a
/// pour touch nothing; finding that out in `sphere_load`, in the setup of
/// its contact loop, cost a sphere three times the instructions this does
/// (callgrind, the pour at 8000), and a loop over the block's zipped rows
/// needs no bounds checks.
fn free_loads(
    ctx: &ForceContext,
    first: usize,
    loads: &mut [Load],
    counts: &mut [u32],
    wall_touching: &mut [u64],
    busy: &mut Vec<usize>,
) {
    let s = ctx.spheres;
    let slots = first..first + loads.len();
    let own = (s.active[slots.clone()].iter())
        .zip(&s.position_m[slots.clone()])
        .zip(&s.radius_m[slots.clone()])
        .zip(&s.mass_kg[slots.clone()])
        .zip(ctx.neighbours.rows(slots));
    let rows = loads.iter_mut().zip(counts).zip(wall_touching);
    for (k, (((load, count), touching), ((((&active, x), &r), &m), (near, partners)))) in
        rows.zip(own).enumerate()
    {
        let near_wall = || {
            let mut near = near;
            while near != 0 {
                let w = near.trailing_zeros() as usize;
                near &= near - 1;
                if ctx.wall_enabled[w] && ctx.walls[w].proximity(x, r).is_some() {
                    return true;
                }
            }
            false
        };
        if active && (near_wall() || partners.iter().any(|&j| s.touches(x, r, j as usize))) {
            busy.push(k);
            continue;
        }
        load.force_n = if active {
            m * ctx.gravity_m_s2
        } else {
            Vec3::zeros()
        };
        load.torque_n_m = Vec3::zeros();
        load.tally = Tally::default();
        (*count, *touching) = (0, 0);
    }
}

/// Force, torque and contact history of sphere `i`. Returns the number of
/// sphere–sphere contacts it has (which may exceed the slots it could fill).
///
/// The new row goes to `next` (scratch, one per block of spheres) while the
/// old one is read, and is copied back at the end: the arithmetic of two
/// tables swapped every step, in one. (Compacting the row in place, as the
/// GPU must, summed in another order and made packing-small's dense bed
/// 25–40 % slower on one thread, cause not isolated.)
fn sphere_load(
    ctx: &ForceContext,
    i: usize,
    load: &mut Load,
    rows: HistoryRows,
    next: &mut Vec<(u32, Vec3)>,
) -> usize {
    let s = ctx.spheres;
    // Inactive spheres never get here: `free_loads` gives them no load.
    debug_assert!(s.active[i], "sphere_load of inactive slot {i}");
    let previously_touching = std::mem::take(rows.wall_touching);
    let (x, r) = (s.position_m[i], s.radius_m[i]);
    // The full state of sphere i is gathered at its first contact: most
    // spheres of a pour touch nothing, and their velocities need not be read.
    let mut me = None;
    let mut force = s.mass_kg[i] * ctx.gravity_m_s2;
    let mut torque = Vec3::zeros();
    let mut tally = Tally::default();
    // Each contact's spring advanced from the one the old row kept for
    // that partner (zero for a new contact).
    next.clear();
    let old = *rows.count as usize;
    let mut n_contacts = 0;
    for j in s.touching(i, ctx.neighbours) {
        let me = me.get_or_insert_with(|| s.body(i));
        let Some(c) = contact::sphere_sphere(me, &s.body(j)) else {
            continue;
        };
        let j = j as u32;
        let (partners, shear) = (&rows.partners[..old], &rows.shear_m[..old]);
        let spring = history::kept_spring(partners, shear, j, n_contacts);
        let r = ctx
            .law
            .respond(ctx.sphere_pair, &c, spring, ctx.dt_s, ctx.update_history);
        force += r.force_n;
        torque += r.torque_n_m;
        tally.elastic_energy_j += 0.5 * r.elastic_energy_j;
        tally.overlap_max_rel = tally.overlap_max_rel.max(c.overlap_ratio());
        if n_contacts < rows.partners.len() {
            next.push((j, r.shear_m));
        }
        n_contacts += 1;
    }
    for (k, &(j, spring)) in next.iter().enumerate() {
        rows.partners[k] = j;
        rows.shear_m[k] = spring;
    }
    *rows.count = n_contacts.min(rows.partners.len()) as u32;
    tally.n_contacts = n_contacts as u32;
    // Only the walls noted near i at the list build, in wall order.
    let mut near = ctx.neighbours.near_walls(i);
    while near != 0 {
        let w = near.trailing_zeros() as usize;
        near &= near - 1;
        let wall = &ctx.walls[w];
        if !ctx.wall_enabled[w] {
            continue;
        }
        let Some(p) = wall.proximity(&x, r) else {
            continue;
        };
        let me = me.get_or_insert_with(|| s.body(i));
        let c = contact::sphere_wall(me, p.normal, p.distance_m);
        let old = if previously_touching & (1 << w) != 0 {
            rows.wall_shear_m[w]
        } else {
            Vec3::zeros()
        };
        let r = ctx
            .law
            .respond(&ctx.wall_pairs[w], &c, old, ctx.dt_s, ctx.update_history);
        force += r.force_n;
        torque += r.torque_n_m;
        rows.wall_shear_m[w] = r.shear_m;
        *rows.wall_touching |= 1 << w;
        tally.elastic_energy_j += r.elastic_energy_j;
        tally.n_wall_contacts += 1;
        tally.overlap_max_rel = tally.overlap_max_rel.max(c.overlap_ratio());
    }
    *load = Load {
        force_n: force,
        torque_n_m: torque,
        tally,
    };
    n_contacts
}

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
