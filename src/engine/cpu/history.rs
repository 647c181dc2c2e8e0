//! Tangential history in fixed contact slots per sphere: the partner's id and
//! the tangential spring displacement. Each step writes a fresh table from
//! the old one (double buffering), so spheres can be processed in parallel;
//! the GPU keeps the same layout.

use crate::physics::Vec3;

pub const NO_PARTNER: u32 = u32::MAX;

#[derive(Debug, Clone)]
pub struct ContactHistory {
    pub capacity: usize,
    /// `capacity` slots per sphere.
    pub partners: Vec<u32>,
    pub shear_m: Vec<Vec3>,
}

impl ContactHistory {
    pub fn new(n_spheres: usize, capacity: usize) -> Self {
        ContactHistory {
            capacity,
            partners: vec![NO_PARTNER; n_spheres * capacity],
            shear_m: vec![Vec3::zeros(); n_spheres * capacity],
        }
    }

    /// Bytes per sphere of one table.
    pub fn bytes_per_sphere(capacity: usize) -> usize {
        capacity * (std::mem::size_of::<u32>() + std::mem::size_of::<Vec3>())
    }

    /// The spring displacement sphere `i` kept for `partner`, zero if none.
    pub fn shear(&self, i: usize, partner: u32) -> Vec3 {
        let slots = i * self.capacity..(i + 1) * self.capacity;
        self.partners[slots.clone()]
            .iter()
            .take_while(|&&p| p != NO_PARTNER)
            .position(|&p| p == partner)
            .map_or(Vec3::zeros(), |k| self.shear_m[slots.start + k])
    }
}
