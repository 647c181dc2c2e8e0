//! The size of the uniform neighbour grid, decided once for every engine:
//! a domain whose grid would need more cells than any engine can index or
//! hold is refused when the scenario loads (by `check`, `run` and `export`
//! alike), with the cell count and the memory it would take.

use crate::physics::Vec3;

/// Most grid cells a scenario may need. Cells are indexed by `u32` on the
/// GPU and the tables hold about 4 bytes per cell in each engine (heads,
/// or counts and starts), so this is 4 GiB of cell table: beyond any
/// device's storage binding, and far beyond what a bed of spheres that
/// fits in memory fills (the bench's 10^8-sphere pour needs 1.3 × 10^8).
pub const MAX_GRID_CELLS: u64 = 1 << 30;

/// Bytes of cell tables per cell in the engines (heads or starts, u32).
pub const BYTES_PER_CELL: u64 = 4;

/// Cells per axis, at least one each, in f64 (so nothing wraps).
fn per_axis(min_m: &Vec3, max_m: &Vec3, cell_m: f64) -> [f64; 3] {
    [0, 1, 2].map(|a| ((max_m[a] - min_m[a]) / cell_m).ceil().max(1.0))
}

/// The cell count of a grid of cubes of edge `cell_m` over the box
/// `[min_m, max_m]`, in f64 (finite or not), for checks and messages.
pub fn cell_count(min_m: &Vec3, max_m: &Vec3, cell_m: f64) -> f64 {
    per_axis(min_m, max_m, cell_m).iter().product()
}

/// Cells per axis of that grid; `None` when their product would exceed
/// `MAX_GRID_CELLS`.
pub fn grid_dims(min_m: &Vec3, max_m: &Vec3, cell_m: f64) -> Option<[usize; 3]> {
    let total = cell_count(min_m, max_m, cell_m);
    (total.is_finite() && total <= MAX_GRID_CELLS as f64)
        .then(|| per_axis(min_m, max_m, cell_m).map(|c| c as usize))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_small_domain_has_its_cells_and_a_huge_one_none() {
        let lo = Vec3::new(-0.02, -0.02, 0.0);
        let hi = Vec3::new(0.02, 0.02, 0.17);
        assert_eq!(grid_dims(&lo, &hi, 0.0048), Some([9, 9, 36]));
        let (lo, hi) = (Vec3::repeat(-100.0), Vec3::repeat(100.0));
        assert_eq!(grid_dims(&lo, &hi, 0.004), None);
        assert!(cell_count(&lo, &hi, 0.004) > 1e14);
        // 295 m with a cell of 4 mm: 4e14 cells, which a u32 would wrap.
        assert_eq!(grid_dims(&Vec3::zeros(), &Vec3::repeat(295.0), 0.004), None);
        assert_eq!(grid_dims(&lo, &hi, f64::MIN_POSITIVE), None);
    }
}
