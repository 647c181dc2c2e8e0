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

/// Centres for `radii_m` (returned in the same order) in the box [lo, hi],
/// each at least `min_gap_m` from the others and from every one of
/// `obstacles` (spheres placed before, e.g. by an earlier particle group).
pub fn random_sequential_addition(
    radii_m: &[f64],
    lo: Vec3,
    hi: Vec3,
    min_gap_m: f64,
    max_attempts: u32,
    obstacles: &[crate::physics::sphere::Sphere],
    rng: &mut SeededRng,
) -> Result<Vec<Vec3>, PlacementFailure> {
    // Obstacles that could reach into the region; the others cannot touch a
    // sphere placed inside it.
    let reaching: Vec<_> = obstacles
        .iter()
        .filter(|o| {
            let reach = o.radius_m + min_gap_m;
            (0..3).all(|a| o.position_m[a] > lo[a] - reach && o.position_m[a] < hi[a] + reach)
        })
        .collect();
    let max_radius = radii_m
        .iter()
        .copied()
        .chain(reaching.iter().map(|o| o.radius_m))
        .fold(0.0, f64::max);
    // Any two spheres that could violate the gap are in neighbouring cells
    // (an obstacle centred outside the region is binned in its edge cell,
    // at most one cell from where it could touch).
    let mut placed = PlacedSpheres::new(lo, hi, 2.0 * max_radius + min_gap_m);
    for o in reaching {
        placed.push(o.position_m, o.radius_m);
    }
    let mut centres: Vec<Vec3> = vec![Vec3::zeros(); radii_m.len()];
    let mut order: Vec<usize> = (0..radii_m.len()).collect();
    // Stable, so equal radii keep their drawn order: deterministic.
    order.sort_by(|&a, &b| radii_m[b].total_cmp(&radii_m[a]));
    for index in order {
        let r = radii_m[index];
        let mut found = false;
        for _ in 0..max_attempts {
            let p = Vec3::new(
                rng.uniform_in(lo.x + r, hi.x - r),
                rng.uniform_in(lo.y + r, hi.y - r),
                rng.uniform_in(lo.z + r, hi.z - r),
            );
            if placed.keeps_the_gap(&p, r, min_gap_m) {
                placed.push(p, r);
                centres[index] = p;
                found = true;
                break;
            }
        }
        if !found {
            return Err(PlacementFailure {
                index,
                attempts: max_attempts,
            });
        }
    }
    Ok(centres)
}

/// Spheres held inline in a cell before the rest spill to a table of their
/// own: a cell of the grid below holds about one sphere at the solid
/// fractions insertion reaches with a narrow size distribution.
const INLINE: usize = 2;

/// The spheres placed so far, binned in a grid of cells no smaller than
/// the largest diameter plus the gap. Each cell keeps its spheres' centres
/// and radii (not their indices) inline, so a row of three cells is one
/// stretch of memory. (A vector per cell chased a pointer per occupied
/// cell: profiled, insertion was most of setting up a run of a million.)
struct PlacedSpheres {
    lo: Vec3,
    cell_m: f64,
    dims: [usize; 3],
    cells: Vec<Cell>,
    /// Spheres beyond `INLINE` in a cell, by cell.
    spilled: std::collections::HashMap<usize, Vec<[f64; 4]>>,
}

#[derive(Clone, Copy, Default)]
struct Cell {
    count: u32,
    /// Centre and radius of each sphere: x, y, z, r.
    inline: [[f64; 4]; INLINE],
}

impl PlacedSpheres {
    fn new(lo: Vec3, hi: Vec3, cell_m: f64) -> Self {
        let dims = (hi - lo).map(|e| ((e / cell_m).floor() as usize).max(1));
        PlacedSpheres {
            lo,
            cell_m,
            dims: [dims.x, dims.y, dims.z],
            cells: vec![Cell::default(); dims.x * dims.y * dims.z],
            spilled: Default::default(),
        }
    }

    fn cell_of(&self, p: &Vec3) -> [usize; 3] {
        let mut c = [0; 3];
        for a in 0..3 {
            c[a] = (((p[a] - self.lo[a]) / self.cell_m) as usize).min(self.dims[a] - 1);
        }
        c
    }

    fn index_of(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// The cells around c, along one axis (clamped to the grid).
    fn span(&self, c: [usize; 3], axis: usize) -> std::ops::RangeInclusive<usize> {
        c[axis].saturating_sub(1)..=(c[axis] + 1).min(self.dims[axis] - 1)
    }

    /// Whether a sphere of radius r at p keeps the gap to every sphere
    /// placed: only those of the 27 cells around p's can be that close.
    fn keeps_the_gap(&self, p: &Vec3, r: f64, min_gap_m: f64) -> bool {
        let c = self.cell_of(p);
        // The home cell first (where an overlap is likeliest), then the
        // rest: the answer does not depend on the order.
        let home = self.index_of(c);
        if !self.cell_keeps_the_gap(home, p, r, min_gap_m) {
            return false;
        }
        for z in self.span(c, 2) {
            for y in self.span(c, 1) {
                for x in self.span(c, 0) {
                    let cell = self.index_of([x, y, z]);
                    if cell != home && !self.cell_keeps_the_gap(cell, p, r, min_gap_m) {
                        return false;
                    }
                }
            }
        }
        true
    }

    fn cell_keeps_the_gap(&self, cell: usize, p: &Vec3, r: f64, min_gap_m: f64) -> bool {
        let keeps = |q: &[f64; 4]| {
            let reach = r + q[3] + min_gap_m;
            (p - Vec3::new(q[0], q[1], q[2])).norm_squared() >= reach * reach
        };
        let c = &self.cells[cell];
        let held = (c.count as usize).min(INLINE);
        c.inline[..held].iter().all(keeps)
            && (c.count as usize <= INLINE || self.spilled[&cell].iter().all(keeps))
    }

    fn push(&mut self, p: Vec3, r: f64) {
        let cell = self.index_of(self.cell_of(&p));
        let c = &mut self.cells[cell];
        let entry = [p.x, p.y, p.z, r];
        if (c.count as usize) < INLINE {
            c.inline[c.count as usize] = entry;
        } else {
            self.spilled.entry(cell).or_default().push(entry);
        }
        c.count += 1;
    }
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
        let centres =
            random_sequential_addition(&radii, lo, hi, 0.1, 10_000, &[], &mut rng).unwrap();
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
    fn spheres_spilled_past_a_cells_inline_slots_are_tested_too() {
        // Cells of edge 2: small spheres share one, more than INLINE of them.
        let mut placed = PlacedSpheres::new(Vec3::zeros(), Vec3::new(6.0, 6.0, 6.0), 2.0);
        let centres: Vec<Vec3> = (0..=INLINE + 1)
            .map(|k| Vec3::new(2.2 + 0.5 * k as f64, 2.5, 2.5))
            .collect();
        for c in &centres {
            placed.push(*c, 0.1);
        }
        assert!(!placed.spilled.is_empty());
        let last = centres.last().unwrap();
        let beside = last + Vec3::new(0.0, 0.15, 0.0);
        assert!(!placed.keeps_the_gap(&beside, 0.1, 0.0));
        assert!(placed.keeps_the_gap(&(last + Vec3::new(0.0, 0.25, 0.0)), 0.1, 0.0));
        // And a sphere in the next cell sees them across the border.
        assert!(!placed.keeps_the_gap(&Vec3::new(2.2, 1.99, 2.5), 0.45, 0.0));
    }

    #[test]
    fn a_wide_size_range_keeps_the_gap() {
        // One large sphere sets the cell edge, so the small ones crowd the
        // cells: the spilled path is the common one here.
        let mut rng = SeededRng::new(5);
        let mut radii: Vec<f64> = (0..400).map(|_| rng.uniform_in(0.1, 0.3)).collect();
        radii.push(1.5);
        let hi = Vec3::new(12.0, 12.0, 12.0);
        let centres =
            random_sequential_addition(&radii, Vec3::zeros(), hi, 0.05, 10_000, &[], &mut rng)
                .unwrap();
        for i in 0..radii.len() {
            for j in 0..i {
                let d = (centres[i] - centres[j]).norm();
                assert!(d >= radii[i] + radii[j] + 0.05, "{i} and {j} too close");
            }
        }
    }

    #[test]
    fn obstacles_are_kept_clear_even_when_larger_or_centred_outside() {
        // Two large earlier spheres: one inside the region, one centred just
        // outside its face and reaching in; small spheres fill around them.
        let mut rng = SeededRng::new(3);
        let hi = Vec3::new(10.0, 10.0, 10.0);
        let obstacles = [
            crate::physics::sphere::Sphere::at_rest(Vec3::new(5.0, 5.0, 5.0), 2.0),
            crate::physics::sphere::Sphere::at_rest(Vec3::new(5.0, 5.0, 11.0), 2.5),
        ];
        let radii = vec![0.3; 600];
        let centres = random_sequential_addition(
            &radii,
            Vec3::zeros(),
            hi,
            0.01,
            10_000,
            &obstacles,
            &mut rng,
        )
        .unwrap();
        let mut nearest = f64::INFINITY;
        for (c, r) in centres.iter().zip(&radii) {
            for o in &obstacles {
                let gap = (c - o.position_m).norm() - r - o.radius_m;
                nearest = nearest.min(gap);
                assert!(gap >= 0.01, "a sphere at {c:?} cuts into an obstacle");
            }
        }
        // The obstacles were approached: the test would see a wrong gap.
        assert!(nearest < 0.2, "{nearest}");
    }

    #[test]
    fn an_impossible_packing_is_reported() {
        // At most 8 unit spheres fit in a cube of edge 4.
        let mut rng = SeededRng::new(1);
        let radii = vec![1.0; 10];
        let hi = Vec3::new(4.0, 4.0, 4.0);
        let err = random_sequential_addition(&radii, Vec3::zeros(), hi, 0.0, 1000, &[], &mut rng)
            .unwrap_err();
        assert!(err.index >= 1 && err.index <= 8, "{err:?}");
    }
}
