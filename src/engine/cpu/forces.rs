//! The force pass, in two passes over blocks of spheres. The first gives
//! each sphere its weight, the pairs in which it is the first sphere (its
//! partners in later slots), each evaluated once, and its walls; it keeps
//! what each pair gives its second sphere (a `PairLoad`) and the pair's
//! advanced spring in the pair's place, and marks the second sphere. The
//! second pass adds, for the marked spheres only, those loads, in row
//! order. Each pass writes only its own spheres' and pairs' memory (the
//! marks are atomic, and only ever set), so the result does not depend on
//! the thread count. Evaluating each pair from both spheres, as the GPU
//! does, cost a dense bed twice the contact law; a separate pass over the
//! pairs, then one over every sphere, cost a pour 1.5 to 1.8 times the
//! instructions of one pass (docs/cost-model.md, "Each contact once").

use std::sync::atomic::{AtomicBool, Ordering};

use rayon::prelude::*;

use super::neighbours::{entry_pair, split_rows, NeighbourList};
use super::{CpuEngine, Load, Spheres, Tally, BLOCK};
use crate::error::{Error, Result};
use crate::physics::contact;
use crate::physics::law::ContactLaw;
use crate::physics::material::PairMaterial;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;

/// What a pair's contact gives its second sphere: the opposite of the force
/// on the first, its own torque, and its half of the contact's tally. Only
/// touching pairs (`PairLoads::touching`) have one written; the others'
/// are stale.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct PairLoad {
    pub force_on_first_n: Vec3,
    pub torque_on_second_n_m: Vec3,
    pub elastic_energy_j: f64,
    pub overlap_ratio: f64,
}

/// The first pass's results: per listed pair whether it touches (kept
/// apart from its load: most pairs of a pour do not, and writing a whole
/// load for each was an eighth of the pour's step, perf at N = 8000) and
/// its load; per sphere whether some pair in which it is second touches.
#[derive(Debug, Default)]
pub(super) struct PairLoads {
    pub touching: Vec<bool>,
    pub loads: Vec<PairLoad>,
    second_touched: Vec<AtomicBool>,
}

impl PairLoads {
    /// Made ready for a new list's pairs, whose springs are `springs` (those
    /// carried over from the last list), among `n_spheres`: a pair with a
    /// spring touched at the last pass; the loads are the next pass's.
    /// (The first pass resets the spring of a pair that stopped touching,
    /// so a pair that does not touch holds a zero spring.) The tables keep
    /// their allocations, and the loads their stale values: only a
    /// touching pair's load is read.
    pub fn renew(&mut self, springs: &[Vec3], n_spheres: usize) {
        self.touching.clear();
        (self.touching).extend(springs.iter().map(|s| *s != Vec3::zeros()));
        self.loads.truncate(springs.len());
        self.loads.resize(springs.len(), PairLoad::default());
        if self.second_touched.len() != n_spheres {
            self.second_touched = (0..n_spheres).map(|_| AtomicBool::new(false)).collect();
        }
    }
}

/// Everything a force evaluation reads.
struct ForceContext<'a> {
    spheres: &'a Spheres,
    neighbours: &'a NeighbourList,
    law: ContactLaw,
    tangential: TangentialLaw,
    /// [a * n_materials + b]: spheres of materials a and b.
    sphere_pairs: &'a [PairMaterial],
    n_materials: usize,
    walls: &'a [WallGeometry],
    /// [w * n_materials + m]: wall w and a sphere of material m.
    wall_pairs: &'a [PairMaterial],
    wall_enabled: &'a [bool],
    gravity_m_s2: Vec3,
    dt_s: f64,
    update_history: bool,
}

impl CpuEngine {
    fn context(&self, law: ContactLaw, update_history: bool) -> ForceContext<'_> {
        ForceContext {
            spheres: &self.spheres,
            neighbours: &self.neighbours,
            law,
            tangential: self.tangential,
            sphere_pairs: &self.sphere_pairs,
            n_materials: self.n_materials,
            walls: &self.walls,
            wall_pairs: &self.wall_pairs,
            wall_enabled: &self.wall_enabled,
            gravity_m_s2: self.gravity_m_s2,
            dt_s: self.dt_s,
            update_history,
        }
    }

    /// Forces on every sphere; advances the springs in place.
    pub(super) fn compute_loads(&mut self, law: ContactLaw, update_history: bool) -> Result<()> {
        let capacity = self.max_contacts;
        let mut pair_loads = std::mem::take(&mut self.pair_loads);
        let mut springs = std::mem::take(&mut self.pair_shear_m);
        let mut loads = std::mem::take(&mut self.loads);
        let mut wall_shear = std::mem::take(&mut self.wall_shear_m);
        let mut wall_touching = std::mem::take(&mut self.wall_touching);
        let overflow = {
            let ctx = self.context(law, update_history);
            let walls = (&mut wall_shear[..], &mut wall_touching[..]);
            let firsts = first_pass(&ctx, &mut pair_loads, &mut springs, &mut loads, walls);
            let seconds = second_pass(&pair_loads, ctx.neighbours, &mut loads);
            // A sphere's count at the first pass is at most its final one,
            // and every sphere's final count is seen once: the largest of
            // both is the largest final count.
            most_contacts(firsts, seconds).filter(|&(_, needed)| needed > capacity)
        };
        self.pair_loads = pair_loads;
        self.pair_shear_m = springs;
        self.loads = loads;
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
}

/// The first pass over blocks of spheres (a block's first-sphere pairs are
/// consecutive). Returns the sphere with the most contacts so far (the
/// earliest of a tie) and their number.
fn first_pass(
    ctx: &ForceContext,
    pair_loads: &mut PairLoads,
    springs: &mut [Vec3],
    loads: &mut [Load],
    (wall_shear, wall_touching): (&mut [Vec3], &mut [u64]),
) -> Option<(usize, usize)> {
    let list = ctx.neighbours;
    let n = list.n_spheres();
    let first = list.first_starts();
    let block_starts: Vec<u32> = (0..=n.div_ceil(BLOCK))
        .map(|b| first[(b * BLOCK).min(n)])
        .collect();
    let marks = &pair_loads.second_touched;
    let pairs = (
        split_rows(&mut pair_loads.touching, &block_starts),
        split_rows(&mut pair_loads.loads, &block_starts),
        split_rows(springs, &block_starts),
    );
    let wall_slots = ctx.walls.len().max(1);
    let spheres = (
        loads.par_chunks_mut(BLOCK),
        wall_shear.par_chunks_mut(BLOCK * wall_slots),
        wall_touching.par_chunks_mut(BLOCK),
    );
    (pairs.into_par_iter(), spheres.into_par_iter())
        .into_par_iter()
        .enumerate()
        .map(|(block, (pairs, spheres))| {
            Some(first_pass_block(ctx, block * BLOCK, pairs, spheres, marks))
        })
        .reduce(|| None, most_contacts)
}

/// The first pass over the block of spheres from slot `first`: their
/// loads so far, their first-sphere pairs' loads and springs, and the
/// marks of those pairs' second spheres. Returns the sphere with the most
/// contacts so far (the earliest of a tie) and their number.
fn first_pass_block(
    ctx: &ForceContext,
    first: usize,
    pairs: (&mut [bool], &mut [PairLoad], &mut [Vec3]),
    (loads, wall_shear, wall_touching): (&mut [Load], &mut [Vec3], &mut [u64]),
    marks: &[AtomicBool],
) -> (usize, usize) {
    let (touching, pair_loads, springs) = pairs;
    let mut busy = Vec::new();
    free_loads(
        ctx,
        first,
        loads,
        wall_touching,
        touching,
        springs,
        &mut busy,
    );
    let wall_slots = ctx.walls.len().max(1);
    let block_pairs = ctx.neighbours.first_starts()[first] as usize;
    let mut most = (first, 0);
    for &k in &busy {
        let i = first + k;
        let pairs = ctx.neighbours.first_starts()[i] as usize - block_pairs;
        let walls = WallRows {
            shear_m: &mut wall_shear[k * wall_slots..(k + 1) * wall_slots],
            previously_touching: std::mem::take(&mut wall_touching[k]),
            touching: &mut wall_touching[k],
        };
        let pairs = (
            &mut touching[pairs..],
            &mut pair_loads[pairs..],
            &mut springs[pairs..],
        );
        let contacts = busy_load(ctx, i, &mut loads[k], pairs, walls, marks);
        if contacts > most.1 {
            most = (i, contacts);
        }
    }
    most
}

/// Gives each sphere of the block from slot `first` that touches nothing
/// (no first-sphere pair within reach, no enabled near wall) its weight
/// (nothing if inactive) and what `busy_load` would find for it: its pairs
/// not touching, no wall spring. The others go to `busy` (their places in
/// the block). Most spheres of a pour touch nothing; in the loop that
/// evaluates contacts a sphere's setup cost three times what this does
/// (callgrind, the pour at 8000), and a loop over the block's zipped rows
/// needs no bounds checks.
///
/// A pair that does not touch keeps a zero spring, so only a pair that
/// touched at the last pass has its spring reset, and only a sphere that
/// had contacts then (or was removed since) has such pairs.
fn free_loads(
    ctx: &ForceContext,
    first: usize,
    loads: &mut [Load],
    wall_touching: &mut [u64],
    touching: &mut [bool],
    springs: &mut [Vec3],
    busy: &mut Vec<usize>,
) {
    let s = ctx.spheres;
    let list = ctx.neighbours;
    let slots = first..first + loads.len();
    let block_pairs = list.first_starts()[first] as usize;
    let row_starts = &list.row_starts()[slots.clone()];
    let first_pairs = list.first_starts()[slots.start..=slots.end].windows(2);
    let own = (s.active[slots.clone()].iter())
        .zip(&s.position_m[slots.clone()])
        .zip(&s.radius_m[slots.clone()])
        .zip(&s.mass_kg[slots.clone()])
        .zip(list.near_walls_of(slots.clone()))
        .zip(row_starts.iter().zip(first_pairs));
    let partners = list.all_partners();
    for (k, ((load, wall_touching), (((((&active, x), &r), &m), &near), (&row_start, pairs)))) in
        loads
            .iter_mut()
            .zip(wall_touching.iter_mut())
            .zip(own)
            .enumerate()
    {
        let pairs = pairs[0] as usize - block_pairs..pairs[1] as usize - block_pairs;
        // The head of the row: the later partners (neighbours.rs).
        let seconds = &partners[row_start as usize..][..pairs.len()];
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
        let touches = |&j: &u32| s.touches(x, r, j as usize);
        if active && (near_wall() || seconds.iter().any(touches)) {
            busy.push(k);
            continue;
        }
        // A sphere that had no contact at the last pass has no touching
        // pair to reset (an escaped one lost its tally when removed).
        if !active || load.tally.n_contacts != 0 {
            for q in pairs {
                if touching[q] {
                    (touching[q], springs[q]) = (false, Vec3::zeros());
                }
            }
        }
        load.force_n = if active {
            m * ctx.gravity_m_s2
        } else {
            Vec3::zeros()
        };
        load.torque_n_m = Vec3::zeros();
        load.tally = Tally::default();
        *wall_touching = 0;
    }
}

/// Force, torque and tally so far of busy sphere `i`: its weight, its
/// first-sphere pairs (`pairs`, from its first) in row order, then its
/// near walls in wall order; its pairs' loads and springs written, their
/// second spheres marked. Returns its number of contacts so far.
fn busy_load(
    ctx: &ForceContext,
    i: usize,
    load: &mut Load,
    (touching, pair_loads, springs): (&mut [bool], &mut [PairLoad], &mut [Vec3]),
    walls: WallRows,
    marks: &[AtomicBool],
) -> usize {
    let s = ctx.spheres;
    let (x, r) = (s.position_m[i], s.radius_m[i]);
    let me = s.body(i);
    let mut force = s.mass_kg[i] * ctx.gravity_m_s2;
    let mut torque = Vec3::zeros();
    let mut tally = Tally::default();
    let seconds = ctx
        .neighbours
        .second_partners(i)
        .iter()
        .map(|&j| j as usize);
    for (q, j) in seconds.enumerate() {
        let c = s
            .touches(&x, r, j)
            .then(|| contact::sphere_sphere(&me, &s.body(j)))
            .flatten();
        let Some(c) = c else {
            if touching[q] {
                (touching[q], springs[q]) = (false, Vec3::zeros());
            }
            continue;
        };
        let pair = &ctx.sphere_pairs
            [ctx.n_materials * usize::from(s.material[i]) + usize::from(s.material[j])];
        let response = ctx.law.respond(
            pair,
            &c,
            springs[q],
            ctx.dt_s,
            ctx.update_history,
            ctx.tangential,
        );
        force += response.force_n;
        torque += response.torque_n_m;
        tally.elastic_energy_j += 0.5 * response.elastic_energy_j;
        tally.overlap_max_rel = tally.overlap_max_rel.max(c.overlap_ratio());
        tally.n_contacts += 1;
        // Sphere j's lever arm, r_j − δ/2; the tangential force on it is
        // the opposite of i's, at the same contact point.
        let lever_second_m = s.radius_m[j] - 0.5 * c.overlap_m;
        pair_loads[q] = PairLoad {
            force_on_first_n: response.force_n,
            torque_on_second_n_m: -lever_second_m * c.normal.cross(&response.tangential_force_n),
            elastic_energy_j: response.elastic_energy_j,
            overlap_ratio: c.overlap_ratio(),
        };
        (touching[q], springs[q]) = (true, response.shear_m);
        marks[j].store(true, Ordering::Relaxed);
    }
    let near = ctx.neighbours.near_walls(i);
    if near != 0 {
        wall_loads(ctx, i, near, walls, (&mut force, &mut torque, &mut tally));
    }
    *load = Load {
        force_n: force,
        torque_n_m: torque,
        tally,
    };
    tally.n_contacts as usize
}

/// The second pass: each marked sphere's loads from the pairs in which it
/// is second, in row order (the marks cleared for the next step). Returns
/// the marked sphere with the most contacts (the earliest of a tie) and
/// their number.
fn second_pass(
    pair_loads: &PairLoads,
    list: &NeighbourList,
    loads: &mut [Load],
) -> Option<(usize, usize)> {
    let marks = &pair_loads.second_touched;
    loads
        .par_chunks_mut(BLOCK)
        .zip(marks.par_chunks(BLOCK))
        .enumerate()
        .map(|(block, (loads, marks))| {
            let mut most = None;
            for (k, (load, mark)) in loads.iter_mut().zip(marks).enumerate() {
                // A plain load first: an atomic swap on every sphere would
                // cost a locked instruction each.
                if !mark.load(Ordering::Relaxed) {
                    continue;
                }
                mark.store(false, Ordering::Relaxed);
                let i = block * BLOCK + k;
                // The tail of the row: the pairs in which i is second.
                let firsts = list.second_partners(i).len();
                for &entry in &list.pairs_of(i)[firsts..] {
                    let (p, _) = entry_pair(entry);
                    if !pair_loads.touching[p] {
                        continue;
                    }
                    let pair = &pair_loads.loads[p];
                    load.force_n -= pair.force_on_first_n;
                    load.torque_n_m += pair.torque_on_second_n_m;
                    let tally = &mut load.tally;
                    tally.elastic_energy_j += 0.5 * pair.elastic_energy_j;
                    tally.overlap_max_rel = tally.overlap_max_rel.max(pair.overlap_ratio);
                    tally.n_contacts += 1;
                }
                most = most_contacts(most, Some((i, load.tally.n_contacts as usize)));
            }
            most
        })
        .reduce(|| None, most_contacts)
}

/// Of two (slot, contacts) pairs, the one with the most contacts (the
/// lower slot of a tie): the same whatever the thread count.
fn most_contacts(a: Option<(usize, usize)>, b: Option<(usize, usize)>) -> Option<(usize, usize)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if (y.1, x.0) > (x.1, y.0) { y } else { x }),
        (x, y) => x.or(y),
    }
}

/// Sphere i's wall springs, updated in place: slot w holds a spring only
/// while bit w of `touching` is set; `previously_touching` is what it was
/// at the last pass (`touching` cleared, for this pass to set).
struct WallRows<'a> {
    shear_m: &'a mut [Vec3],
    touching: &'a mut u64,
    previously_touching: u64,
}

/// Adds sphere i's contacts with the walls noted near it (bits of `near`)
/// to its force, torque and tally, in wall order.
fn wall_loads(
    ctx: &ForceContext,
    i: usize,
    mut near: u64,
    walls: WallRows,
    (force, torque, tally): (&mut Vec3, &mut Vec3, &mut Tally),
) {
    let s = ctx.spheres;
    let (x, r) = (s.position_m[i], s.radius_m[i]);
    let mut me = None;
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
        let old = if walls.previously_touching & (1 << w) != 0 {
            walls.shear_m[w]
        } else {
            Vec3::zeros()
        };
        let r = ctx.law.respond(
            &ctx.wall_pairs[w * ctx.n_materials + usize::from(s.material[i])],
            &c,
            old,
            ctx.dt_s,
            ctx.update_history,
            ctx.tangential,
        );
        *force += r.force_n;
        *torque += r.torque_n_m;
        walls.shear_m[w] = r.shear_m;
        *walls.touching |= 1 << w;
        tally.elastic_energy_j += r.elastic_energy_j;
        tally.n_wall_contacts += 1;
        tally.overlap_max_rel = tally.overlap_max_rel.max(c.overlap_ratio());
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Engine;
    use crate::scenario::distribution::SeededRng;
    use crate::scenario::Model;

    /// Each pair is evaluated once, from its first sphere; its second sphere
    /// gets the opposite force, a torque from its own lever arm and half the
    /// energy. Checked against the contact law evaluated from each sphere's
    /// own side, with its own view of the spring (the opposite of its
    /// partner's), summed over its contacts: a wrong sign, lever arm or
    /// share, or a contact given to the wrong sphere, shows.
    #[test]
    fn each_sphere_gets_what_the_law_gives_it_from_its_own_side() {
        let ids: Vec<u32> =
            (0..super::super::tests::packing_small().spheres.len() as u32).collect();
        let scenario = super::super::tests::jittered_lattice(&ids, &mut SeededRng::new(5));
        let mut engine = CpuEngine::new(&scenario).unwrap();
        for _ in 0..5 {
            engine.step().unwrap();
        }
        // The loads of this state, springs as they are (not advanced).
        engine.setup_loads().unwrap();
        let Model::Dem(law) = engine.model else {
            panic!("packing-small is a DEM scenario");
        };
        let springs = engine.history_by_id();
        let s = &engine.spheres;
        let (mut checked, mut with_spring) = (0, 0);
        let largest = engine
            .loads
            .iter()
            .map(|l| l.force_n.norm())
            .fold(0.0, f64::max);
        for i in (0..s.active.len()).filter(|&i| s.active[i]) {
            let load = &engine.loads[i];
            if load.tally.n_wall_contacts != 0 {
                continue;
            }
            let (mut force, mut torque) = (s.mass_kg[i] * engine.gravity_m_s2, Vec3::zeros());
            let (mut energy, mut contacts) = (0.0, 0);
            for &(partner, spring) in &springs[s.id[i] as usize] {
                let j = engine.slot_of_id[partner as usize] as usize;
                let c = contact::sphere_sphere(&s.body(i), &s.body(j)).unwrap();
                let pair = &engine.sphere_pairs
                    [engine.n_materials * usize::from(s.material[i]) + usize::from(s.material[j])];
                let r = law.respond(pair, &c, spring, engine.dt_s, false, engine.tangential);
                (force, torque) = (force + r.force_n, torque + r.torque_n_m);
                energy += 0.5 * r.elastic_energy_j;
                contacts += 1;
                with_spring += usize::from(spring != Vec3::zeros());
            }
            assert_eq!(load.tally.n_contacts, contacts, "slot {i}");
            assert!(
                (load.force_n - force).norm() <= 1e-12 * largest,
                "slot {i}: force {} against {force}",
                load.force_n
            );
            let torque_scale = largest * s.radius_m[i];
            assert!(
                (load.torque_n_m - torque).norm() <= 1e-12 * torque_scale,
                "slot {i}: torque {} against {torque}",
                load.torque_n_m
            );
            assert!((load.tally.elastic_energy_j - energy).abs() <= 1e-12 * energy.max(1e-30));
            checked += 1;
        }
        assert!(
            checked > 500 && with_spring > 1000,
            "{checked} spheres, {with_spring} springs"
        );
    }
}
