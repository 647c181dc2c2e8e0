//! The force pass: every sphere's force, torque and contact tally from its
//! Verlet-list partners and near walls, the contact history advanced in place.

use rayon::prelude::*;

use super::history::{self, ContactHistory};
use super::neighbours::NeighbourList;
use super::{CpuEngine, Load, Spheres, Tally, BLOCK};
use crate::error::{Error, Result};
use crate::physics::contact;
use crate::physics::law::ContactLaw;
use crate::physics::material::PairMaterial;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;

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

    /// Forces on every sphere; advances the contact history in place.
    pub(super) fn compute_loads(&mut self, law: ContactLaw, update_history: bool) -> Result<()> {
        let capacity = self.history.capacity;
        let wall_slots = self.walls.len().max(1);
        let mut loads = std::mem::take(&mut self.loads);
        let mut history = std::mem::replace(&mut self.history, ContactHistory::new(0, 0));
        let mut wall_shear = std::mem::take(&mut self.wall_shear_m);
        let mut wall_touching = std::mem::take(&mut self.wall_touching);
        let overflow = {
            let ctx = self.context(law, update_history);
            // Blocks of spheres per rayon item: with one sphere per item the
            // per-item costs of the zipped producers weigh on the pass.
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
}

/// Of two (slot, contacts needed) overflows, the one with the most contacts
/// (the earlier of a tie, with `a` before `b`): the same whatever the thread
/// count.
fn most_contacts(a: Option<(usize, usize)>, b: Option<(usize, usize)>) -> Option<(usize, usize)> {
    match (a, b) {
        (Some(x), Some(y)) => Some(if y.1 > x.1 { y } else { x }),
        (x, y) => x.or(y),
    }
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
/// GPU must, sums in another order and was slower in a dense bed:
/// docs/cost-model.md, "Measurements behind code choices".)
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
        let pair = &ctx.sphere_pairs
            [ctx.n_materials * usize::from(s.material[i]) + usize::from(s.material[j as usize])];
        let r = ctx.law.respond(
            pair,
            &c,
            spring,
            ctx.dt_s,
            ctx.update_history,
            ctx.tangential,
        );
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
        let r = ctx.law.respond(
            &ctx.wall_pairs[w * ctx.n_materials + usize::from(s.material[i])],
            &c,
            old,
            ctx.dt_s,
            ctx.update_history,
            ctx.tangential,
        );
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
