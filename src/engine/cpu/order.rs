//! Spatial re-sorting: the engine keeps its spheres in the order of their
//! grid cells, re-sorted at every fourth neighbour-list build, so a sphere's
//! neighbours lie close to it in memory. Generated spheres have random ids
//! (random sequential addition), and at 64 000 spheres two thirds of the
//! force pass went on cache misses fetching listed partners (profiled:
//! `radius_m[j]`, `position_m[j]`).
//!
//! A sphere's place in the arrays is its *slot*; its *id* (the scenario's
//! numbering) is what every output uses. The GPU's `reorder.wgsl` and
//! `reorder_history.wgsl` do the same for its sorted grid.

use rayon::prelude::*;

use super::CpuEngine;

/// `values` rearranged so that new slot k holds what old slot `order[k]` did.
pub(super) fn gather<T: Copy + Send + Sync>(values: &mut Vec<T>, order: &[u32]) {
    *values = order.par_iter().map(|&old| values[old as usize]).collect();
}

/// As `gather`, for tables of `width` entries per sphere.
fn gather_rows<T: Copy + Send + Sync>(values: &mut Vec<T>, width: usize, order: &[u32]) {
    *values = order
        .par_iter()
        .flat_map_iter(|&old| values[old as usize * width..][..width].iter().copied())
        .collect();
}

/// The inverse of a permutation: `inverse(p)[p[k]] == k`.
fn inverse(permutation: &[u32]) -> Vec<u32> {
    let mut inverse = vec![0u32; permutation.len()];
    for (k, &p) in permutation.iter().enumerate() {
        inverse[p as usize] = k as u32;
    }
    inverse
}

impl CpuEngine {
    /// Puts the spheres in cell order (inactive ones last), keeping slots in
    /// a cell in their present order, so the result is deterministic.
    pub(super) fn sort_by_cell(&mut self) {
        let cells = self.neighbours.cells();
        let s = &self.spheres;
        let key = |slot: usize| {
            if s.active[slot] {
                cells.index(cells.coords(&s.position_m[slot])) as u32
            } else {
                u32::MAX
            }
        };
        let keys: Vec<u32> = (0..s.active.len()).into_par_iter().map(key).collect();
        let mut order: Vec<u32> = (0..keys.len() as u32).collect();
        order.par_sort_by_key(|&slot| keys[slot as usize]);
        if order.iter().enumerate().all(|(k, &old)| k == old as usize) {
            return;
        }
        self.reorder(&order);
    }

    /// Moves every per-sphere table to the new slot order.
    fn reorder(&mut self, order: &[u32]) {
        let s = &mut self.spheres;
        gather(&mut s.position_m, order);
        gather(&mut s.velocity_m_s, order);
        gather(&mut s.angular_velocity_rad_s, order);
        gather(&mut s.radius_m, order);
        gather(&mut s.mass_kg, order);
        gather(&mut s.inv_mass, order);
        gather(&mut s.inv_inertia, order);
        gather(&mut s.material, order);
        gather(&mut s.active, order);
        gather(&mut s.previous_position_m, order);
        gather(&mut s.id, order);
        self.slot_of_id = inverse(&s.id);
        gather(&mut self.loads, order);
        gather(&mut self.wall_touching, order);
        gather_rows(&mut self.wall_shear_m, self.walls.len().max(1), order);
        // The springs name their partners by slot: moved to the new slots
        // and renamed, per sphere, until the next build finds them.
        let kept = self.take_kept_contacts();
        self.kept = Some(kept.reordered(order, &inverse(order)));
        // The list's build positions are per slot: it is rebuilt next.
        self.neighbours.invalidate();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::Engine;
    use crate::physics::sphere::Sphere;
    use crate::scenario::distribution::SeededRng;

    /// Re-sorting moves state between slots and nothing else: every sphere
    /// keeps its state, contacts and springs, and forces recomputed in the
    /// new order agree to round-off (their sums run in another order).
    #[test]
    fn re_sorting_changes_no_sphere_contact_or_spring() {
        // A jittered lattice of touching spheres, moving, with ids shuffled
        // so that id order is far from cell order.
        let mut rng = SeededRng::new(11);
        let shuffled = |n: usize, rng: &mut SeededRng| {
            let mut p: Vec<u32> = (0..n as u32).collect();
            for k in (1..n).rev() {
                p.swap(k, (rng.uniform() * (k + 1) as f64) as usize % (k + 1));
            }
            p
        };
        let n = super::super::tests::packing_small().spheres.len();
        let ids = shuffled(n, &mut rng);
        let scattered = shuffled(n, &mut rng);
        let scenario = super::super::tests::jittered_lattice(&ids, &mut rng);
        let mut engine = CpuEngine::new(&scenario).unwrap();
        engine.step().unwrap();
        // The engine starts in cell order: scatter its slots first.
        engine.reorder(&scattered);
        engine.setup_loads().unwrap();
        let (spheres, pairs) = (engine.spheres().unwrap(), engine.contact_pairs());
        let (history, forces) = (engine.history_by_id(), engine.forces_n());
        assert!(pairs.len() > 500, "{} contacts", pairs.len());
        assert!(history.iter().flatten().any(|(_, s)| s.norm() > 0.0));

        let scattered_ids = engine.spheres.id.clone();
        engine.sort_by_cell();
        assert_ne!(engine.spheres.id, scattered_ids, "nothing moved");
        engine.setup_loads().unwrap();
        let same = |a: &Sphere, b: &Sphere| {
            a.position_m == b.position_m
                && a.velocity_m_s == b.velocity_m_s
                && a.angular_velocity_rad_s == b.angular_velocity_rad_s
                && a.radius_m == b.radius_m
        };
        let after = engine.spheres().unwrap();
        assert!(spheres
            .iter()
            .zip(&after)
            .all(|(a, b)| a.0 == b.0 && same(&a.1, &b.1)));
        assert_eq!(engine.contact_pairs(), pairs);
        assert_eq!(engine.history_by_id(), history);
        let largest = forces.iter().map(|f| f.norm()).fold(0.0, f64::max);
        for (id, (a, b)) in forces.iter().zip(engine.forces_n()).enumerate() {
            assert!(
                (a - b).norm() <= 1e-12 * largest,
                "sphere {id}: {a} against {b}"
            );
        }
    }
}
