//! Random sequential addition: each sphere in turn is dropped at a uniformly
//! random position inside the region (the whole sphere inside) until it keeps
//! the minimum gap to every sphere already placed. Spheres are placed largest
//! first, so the small ones fill the gaps left between the large ones (in
//! drawn order a 2000-sphere pour region at 29 % solid jams before the end).

use super::distribution::SeededRng;
use crate::physics::Vec3;

/// Why a sphere could not be placed.
#[derive(Debug, Clone, PartialEq)]
pub struct PlacementFailure {
    /// Index of the sphere that found no room.
    pub index: usize,
    pub attempts: u32,
}

/// Centres for `radii_m` (returned in the same order) in the box [lo, hi].
pub fn random_sequential_addition(
    radii_m: &[f64],
    lo: Vec3,
    hi: Vec3,
    min_gap_m: f64,
    max_attempts: u32,
    rng: &mut SeededRng,
) -> Result<Vec<Vec3>, PlacementFailure> {
    let max_radius = radii_m.iter().copied().fold(0.0, f64::max);
    // Any two spheres that could violate the gap are in neighbouring cells.
    let cell_m = 2.0 * max_radius + min_gap_m;
    let dims = (hi - lo).map(|e| ((e / cell_m).floor() as usize).max(1));
    let cell_of = |p: &Vec3| -> [usize; 3] {
        let mut c = [0; 3];
        for a in 0..3 {
            c[a] = (((p[a] - lo[a]) / cell_m) as usize).min(dims[a] - 1);
        }
        c
    };
    let index_of = |c: [usize; 3]| (c[2] * dims.y + c[1]) * dims.x + c[0];
    // Each cell keeps its spheres' centres and radii (not their indices):
    // a test reads one place, not three (profiled: the insertion of a
    // million spheres was half of setting up the GPU engine's run).
    let mut cells: Vec<Vec<(Vec3, f64)>> = vec![Vec::new(); dims.x * dims.y * dims.z];
    let mut centres: Vec<Vec3> = vec![Vec3::zeros(); radii_m.len()];
    let mut order: Vec<usize> = (0..radii_m.len()).collect();
    // Stable, so equal radii keep their drawn order: deterministic.
    order.sort_by(|&a, &b| radii_m[b].total_cmp(&radii_m[a]));
    let keeps_the_gap = |p: &Vec3, r: f64, cell: &[(Vec3, f64)]| {
        cell.iter().all(|(q, r_q)| {
            let reach = r + r_q + min_gap_m;
            (p - q).norm_squared() >= reach * reach
        })
    };

    for index in order {
        let r = radii_m[index];
        let mut placed = false;
        for _ in 0..max_attempts {
            let p = Vec3::new(
                rng.uniform_in(lo.x + r, hi.x - r),
                rng.uniform_in(lo.y + r, hi.y - r),
                rng.uniform_in(lo.z + r, hi.z - r),
            );
            let c = cell_of(&p);
            // The home cell first (where an overlap is likeliest), then the
            // rest: the answer does not depend on the order.
            let mut free = keeps_the_gap(&p, r, &cells[index_of(c)]);
            'search: for z in c[2].saturating_sub(1)..=(c[2] + 1).min(dims.z - 1) {
                for y in c[1].saturating_sub(1)..=(c[1] + 1).min(dims.y - 1) {
                    for x in c[0].saturating_sub(1)..=(c[0] + 1).min(dims.x - 1) {
                        if !free {
                            break 'search;
                        }
                        if [x, y, z] != c {
                            free = keeps_the_gap(&p, r, &cells[index_of([x, y, z])]);
                        }
                    }
                }
            }
            if free {
                cells[index_of(c)].push((p, r));
                centres[index] = p;
                placed = true;
                break;
            }
        }
        if !placed {
            return Err(PlacementFailure {
                index,
                attempts: max_attempts,
            });
        }
    }
    Ok(centres)
}

/// A unit vector uniformly distributed on the sphere.
pub fn random_direction(rng: &mut SeededRng) -> Vec3 {
    let z = rng.uniform_in(-1.0, 1.0);
    let phi = 2.0 * std::f64::consts::PI * rng.uniform();
    let s = libm::sqrt(1.0 - z * z);
    Vec3::new(s * libm::cos(phi), s * libm::sin(phi), z)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn placed_spheres_keep_the_gap_and_the_region() {
        let mut rng = SeededRng::new(11);
        let radii: Vec<f64> = (0..300).map(|_| rng.uniform_in(0.5, 1.0)).collect();
        let lo = Vec3::zeros();
        let hi = Vec3::new(20.0, 20.0, 20.0);
        let centres = random_sequential_addition(&radii, lo, hi, 0.1, 10_000, &mut rng).unwrap();
        for i in 0..radii.len() {
            for a in 0..3 {
                assert!(centres[i][a] - radii[i] >= lo[a] && centres[i][a] + radii[i] <= hi[a]);
            }
            for j in 0..i {
                let d = (centres[i] - centres[j]).norm();
                assert!(d >= radii[i] + radii[j] + 0.1, "{i} and {j} too close");
            }
        }
    }

    #[test]
    fn an_impossible_packing_is_reported() {
        // At most 8 unit spheres fit in a cube of edge 4.
        let mut rng = SeededRng::new(1);
        let radii = vec![1.0; 10];
        let hi = Vec3::new(4.0, 4.0, 4.0);
        let err =
            random_sequential_addition(&radii, Vec3::zeros(), hi, 0.0, 1000, &mut rng).unwrap_err();
        assert!(err.index >= 1 && err.index <= 8, "{err:?}");
    }
}
