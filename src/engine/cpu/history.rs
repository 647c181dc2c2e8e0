//! Tangential history. While a neighbour list stands, each listed pair keeps
//! its spring with the pair (`pair_shear_m`, in the list's pair order, seen
//! from the pair's first sphere): the force pass reads and writes it where
//! it evaluates the pair, with no search. Before a sphere's pairs had a
//! row of slots of their own, searched at every contact; the first read of
//! each busy row was 29 % of a dense bed's profile (docs/cost-model.md).
//!
//! Between two lists (a rebuild, a re-sort of the slots, a checkpoint) the
//! springs live per sphere, as `KeptContacts`: each sphere's partners and
//! springs seen from it, so that the next list finds them whatever slot
//! either sphere is in and whichever of the two comes first. The GPU keeps
//! the per-sphere form throughout (a table of slots per sphere, compacted in
//! place), so its rows list the same contacts, in another order.

use rayon::prelude::*;

use super::neighbours::{entry_pair, split_rows, NeighbourList};
use crate::physics::Vec3;

/// Each sphere's contacts with a spring, seen from that sphere: partner
/// slot and spring, sphere i's at `start[i]..start[i + 1]`. Only springs
/// that are not exactly zero are kept (a new contact starts from zero, so
/// the two act the same).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct KeptContacts {
    pub start: Vec<u32>,
    pub partners: Vec<u32>,
    pub shear_m: Vec<Vec3>,
}

impl KeptContacts {
    /// The springs of a list's pairs, per sphere: the first sphere of a
    /// pair keeps its spring, the second the opposite one (its own view of
    /// the same displacement).
    pub fn of_pairs(list: &NeighbourList, pair_shear_m: &[Vec3]) -> Self {
        Self::collect(list.n_spheres(), |i, row| {
            let (partners, pairs) = (list.partners_of(i), list.pairs_of(i));
            for (&j, &entry) in partners.iter().zip(pairs) {
                let (p, second) = entry_pair(entry);
                let spring = pair_shear_m[p];
                if spring != Vec3::zeros() {
                    row.push((j, if second { -spring } else { spring }));
                }
            }
        })
    }

    /// The rows `fill(i, row)` makes for each of `n` spheres, made in
    /// parallel blocks of spheres (one allocation per block, not per row)
    /// and joined in order.
    fn collect(n: usize, fill: impl Fn(usize, &mut Vec<(u32, Vec3)>) + Sync) -> Self {
        const BLOCK: usize = 256;
        // Per block: its rows one after the other, and each row's length.
        type Rows = (Vec<(u32, Vec3)>, Vec<u32>);
        let blocks: Vec<Rows> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let (mut rows, mut counts) = (Vec::new(), Vec::new());
                for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                    let before = rows.len();
                    fill(i, &mut rows);
                    counts.push((rows.len() - before) as u32);
                }
                (rows, counts)
            })
            .collect();
        let mut kept = KeptContacts {
            start: vec![0],
            ..KeptContacts::default()
        };
        let mut total = 0;
        for (rows, counts) in &blocks {
            kept.partners.extend(rows.iter().map(|&(j, _)| j));
            kept.shear_m.extend(rows.iter().map(|&(_, s)| s));
            for &count in counts {
                total += count;
                kept.start.push(total);
            }
        }
        kept
    }

    /// Sphere i's kept partners and springs.
    pub fn row(&self, i: usize) -> (&[u32], &[Vec3]) {
        let used = self.start[i] as usize..self.start[i + 1] as usize;
        (&self.partners[used.clone()], &self.shear_m[used])
    }

    /// The springs moved to new slots: new slot k holds what old slot
    /// `order[k]` did, partners renamed by `new_slot` (the inverse of
    /// `order`).
    pub fn reordered(&self, order: &[u32], new_slot: &[u32]) -> Self {
        Self::collect(order.len(), |k, row| {
            let (partners, shear) = self.row(order[k] as usize);
            let renamed = partners.iter().map(|&j| new_slot[j as usize]);
            row.extend(renamed.zip(shear.iter().copied()));
        })
    }

    /// The spring of each of a list's pairs, written to `springs`: what its
    /// first sphere kept for its second, zero for a pair without one.
    /// `springs` keeps its allocation: a pour rebuilds its list every few
    /// steps, and fresh tables cost page faults each time.
    pub fn pair_springs(&self, list: &NeighbourList, springs: &mut Vec<Vec3>) {
        springs.clear();
        springs.resize(list.n_pairs(), Vec3::zeros());
        let rows = split_rows(springs, list.first_starts());
        rows.into_par_iter().enumerate().for_each(|(i, row)| {
            let (kept_partners, kept_shear) = self.row(i);
            for (spring, &j) in row.iter_mut().zip(list.second_partners(i)) {
                if let Some(k) = kept_partners.iter().position(|&p| p == j) {
                    *spring = kept_shear[k];
                }
            }
        });
    }

    /// Bytes per sphere with `contacts` kept springs.
    pub fn bytes_per_sphere(contacts: usize) -> usize {
        4 + contacts * (std::mem::size_of::<u32>() + std::mem::size_of::<Vec3>())
    }
}
