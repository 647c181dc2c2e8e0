//! The seed paper's collision response (Venetillo & Celes 2007, after
//! Jakobsen 2001): after a position-Verlet step, overlapping spheres are
//! pushed apart, each by its inverse-mass share of the overlap; walls, of
//! infinite mass, take none of it. Run as Jacobi iterations: every sphere's
//! correction is computed from the same positions, then all are applied
//! scaled by a relaxation factor.

use super::Vec3;

/// Displacement of sphere i that removes its share of an overlap `overlap_m`
/// along `normal` (from the other body to i), given both inverse masses
/// (`inv_mass_other = 0` for a wall).
pub fn correction(normal: &Vec3, overlap_m: f64, inv_mass_self: f64, inv_mass_other: f64) -> Vec3 {
    normal * (overlap_m * inv_mass_self / (inv_mass_self + inv_mass_other))
}
