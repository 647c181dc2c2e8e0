//! Tangential history in fixed contact slots per sphere: the partner's slot
//! and the tangential spring displacement, and how many slots are in use.
//! One table, updated in place: each sphere rewrites only its own row (so
//! spheres are processed in parallel). The force pass assembles a sphere's
//! new row in a scratch row while it reads the old one, then writes it back
//! (see `sphere_load`); two whole tables, swapped every step, held twice
//! the memory for the same state. The GPU keeps the same table, compacting
//! each row in place instead (a GPU thread has no scratch row of
//! `capacity` slots), so its rows list the same contacts in another order.

use crate::physics::Vec3;

/// What `contact_pairs`-style readers see past a sphere's used slots.
pub const NO_PARTNER: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct ContactHistory {
    pub capacity: usize,
    /// Used slots of each sphere (the first `count[i]` of its row).
    pub count: Vec<u32>,
    /// `capacity` slots per sphere; slots past `count` hold stale data.
    pub partners: Vec<u32>,
    pub shear_m: Vec<Vec3>,
}

impl ContactHistory {
    pub fn new(n_spheres: usize, capacity: usize) -> Self {
        ContactHistory {
            capacity,
            count: vec![0; n_spheres],
            partners: vec![NO_PARTNER; n_spheres * capacity],
            shear_m: vec![Vec3::zeros(); n_spheres * capacity],
        }
    }

    /// Bytes per sphere of the table.
    pub fn bytes_per_sphere(capacity: usize) -> usize {
        4 + capacity * (std::mem::size_of::<u32>() + std::mem::size_of::<Vec3>())
    }

    /// Sphere `i`'s partners and their spring displacements, in the order
    /// they were met (the neighbour list's).
    #[inline]
    pub fn row(&self, i: usize) -> (&[u32], &[Vec3]) {
        let used = i * self.capacity..i * self.capacity + self.count[i] as usize;
        (&self.partners[used.clone()], &self.shear_m[used])
    }
}

/// The spring displacement a row (its used slots: `partners`, `shear_m`)
/// kept for `partner`, zero if none. `hint`: the slot to look at first. A
/// sphere meets its partners in the same order step after step (the list's
/// order), so a contact is usually where it was, and the search of the row
/// (quadratic in the contacts of a sphere) is skipped.
#[inline]
pub fn kept_spring(partners: &[u32], shear_m: &[Vec3], partner: u32, hint: usize) -> Vec3 {
    if partners.get(hint) == Some(&partner) {
        return shear_m[hint];
    }
    partners
        .iter()
        .position(|&p| p == partner)
        .map_or(Vec3::zeros(), |k| shear_m[k])
}
