//! Uniform grid over the domain, cell edge = largest sphere diameter, so every
//! contact partner of a sphere lies in its own or one of the 26 neighbouring
//! cells. Two structures answer "which spheres are in cell c":
//! - `linked-list`: the seed paper's per-cell lists (a head per cell, a next
//!   pointer per sphere);
//! - `sorted`: a counting sort by cell (histogram, exclusive prefix sum,
//!   scatter), so a cell's spheres are contiguous.
//!
//! Both are built serially in index order, so the order in which a sphere
//! meets its neighbours — and with it every floating-point sum — does not
//! depend on the thread count.

use crate::physics::Vec3;
use crate::scenario::{Domain, GridKind};

const EMPTY: u32 = u32::MAX;

/// Geometry of the cells.
#[derive(Debug, Clone)]
pub struct CellGrid {
    origin_m: Vec3,
    cell_m: f64,
    dims: [usize; 3],
}

impl CellGrid {
    /// The grid of cells of edge `cell_m` (at least the largest diameter)
    /// over the domain. `Scenario::load` refuses a domain whose grid of the
    /// largest diameter would exceed `cells::MAX_GRID_CELLS`, so a loaded
    /// scenario's grid always fits.
    pub fn new(domain: &Domain, cell_m: f64) -> Self {
        let dims = crate::scenario::cells::grid_dims(&domain.min_m, &domain.max_m, cell_m)
            .expect("Scenario::load bounds the grid's cells (scenario::cells)");
        CellGrid {
            origin_m: domain.min_m,
            cell_m,
            dims,
        }
    }

    pub fn n_cells(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    pub fn dims(&self) -> [usize; 3] {
        self.dims
    }

    /// Cell coordinates of a point, clamped to the grid.
    pub fn coords(&self, x: &Vec3) -> [usize; 3] {
        [0, 1, 2].map(|a| {
            let c = ((x[a] - self.origin_m[a]) / self.cell_m).floor();
            (c.max(0.0) as usize).min(self.dims[a] - 1)
        })
    }

    pub fn index(&self, c: [usize; 3]) -> usize {
        (c[2] * self.dims[1] + c[1]) * self.dims[0] + c[0]
    }

    /// Calls `f` for the cell of `x` and its neighbours, in a fixed order.
    pub fn for_each_neighbour_cell(&self, x: &Vec3, mut f: impl FnMut(usize)) {
        let c = self.coords(x);
        let range = |a: usize| c[a].saturating_sub(1)..=(c[a] + 1).min(self.dims[a] - 1);
        for z in range(2) {
            for y in range(1) {
                for x in range(0) {
                    f(self.index([x, y, z]));
                }
            }
        }
    }
}

#[derive(Debug, Clone)]
enum CellContents {
    LinkedList {
        head: Vec<u32>,
        next: Vec<u32>,
    },
    Sorted {
        cell_start: Vec<u32>,
        order: Vec<u32>,
    },
}

/// A neighbour structure of either kind over a `CellGrid`.
#[derive(Debug, Clone)]
pub struct NeighbourGrid {
    pub cells: CellGrid,
    contents: CellContents,
    /// Cell of each sphere at the last build (scratch for the sort).
    cell_of: Vec<u32>,
}

impl NeighbourGrid {
    pub fn new(kind: GridKind, cells: CellGrid, n_spheres: usize) -> Self {
        let n_cells = cells.n_cells();
        let contents = match kind {
            GridKind::LinkedList => CellContents::LinkedList {
                head: vec![EMPTY; n_cells],
                next: vec![EMPTY; n_spheres],
            },
            GridKind::Sorted => CellContents::Sorted {
                cell_start: vec![0; n_cells + 1],
                order: Vec::with_capacity(n_spheres),
            },
        };
        NeighbourGrid {
            cells,
            contents,
            cell_of: vec![0; n_spheres],
        }
    }

    /// Bytes held per sphere and per cell (for memory estimates).
    pub fn bytes(kind: GridKind, n_spheres: usize, n_cells: usize) -> usize {
        let per_sphere = 4 + 4; // cell_of + next (or order)
        let per_cell = match kind {
            GridKind::LinkedList => 4,
            GridKind::Sorted => 4,
        };
        per_sphere * n_spheres + per_cell * (n_cells + 1)
    }

    /// Bins the active spheres by the cell of their centre.
    pub fn build(&mut self, positions: &[Vec3], active: &[bool]) {
        for (i, x) in positions.iter().enumerate() {
            self.cell_of[i] = self.cells.index(self.cells.coords(x)) as u32;
        }
        match &mut self.contents {
            CellContents::LinkedList { head, next } => {
                head.fill(EMPTY);
                for i in (0..positions.len()).filter(|&i| active[i]) {
                    let c = self.cell_of[i] as usize;
                    next[i] = head[c];
                    head[c] = i as u32;
                }
            }
            CellContents::Sorted { cell_start, order } => {
                // Histogram into cell_start[c + 1], then an inclusive scan
                // turns it into each cell's start offset.
                cell_start.fill(0);
                for i in (0..positions.len()).filter(|&i| active[i]) {
                    cell_start[self.cell_of[i] as usize + 1] += 1;
                }
                for c in 1..cell_start.len() {
                    cell_start[c] += cell_start[c - 1];
                }
                let mut cursor = cell_start.clone();
                order.clear();
                order.resize(cell_start[cell_start.len() - 1] as usize, EMPTY);
                for i in (0..positions.len()).filter(|&i| active[i]) {
                    let c = self.cell_of[i] as usize;
                    order[cursor[c] as usize] = i as u32;
                    cursor[c] += 1;
                }
            }
        }
    }

    /// Sphere ids per cell, each list sorted (for tests of the GPU twin).
    pub fn cell_contents(&self) -> Vec<Vec<u32>> {
        let mut cells = vec![Vec::new(); self.cells.n_cells()];
        match &self.contents {
            CellContents::LinkedList { head, next } => {
                for (c, members) in cells.iter_mut().enumerate() {
                    let mut j = head[c];
                    while j != EMPTY {
                        members.push(j);
                        j = next[j as usize];
                    }
                }
            }
            CellContents::Sorted { cell_start, order } => {
                for (c, members) in cells.iter_mut().enumerate() {
                    members.extend(&order[cell_start[c] as usize..cell_start[c + 1] as usize]);
                }
            }
        }
        cells.iter_mut().for_each(|m| m.sort_unstable());
        cells
    }

    /// Calls `f` with every binned sphere in the cells around `x` (the
    /// sphere at `x` itself included), in a fixed order.
    pub fn for_each_candidate(&self, x: &Vec3, mut f: impl FnMut(usize)) {
        self.cells
            .for_each_neighbour_cell(x, |c| match &self.contents {
                CellContents::LinkedList { head, next } => {
                    let mut j = head[c];
                    while j != EMPTY {
                        f(j as usize);
                        j = next[j as usize];
                    }
                }
                CellContents::Sorted { cell_start, order } => {
                    for &j in &order[cell_start[c] as usize..cell_start[c + 1] as usize] {
                        f(j as usize);
                    }
                }
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeSet;

    fn cell_sets(grid: &NeighbourGrid, positions: &[Vec3]) -> Vec<BTreeSet<usize>> {
        positions
            .iter()
            .map(|x| {
                let mut set = BTreeSet::new();
                grid.for_each_candidate(x, |j| {
                    set.insert(j);
                });
                set
            })
            .collect()
    }

    #[test]
    fn both_structures_hold_the_same_spheres_per_cell_neighbourhood() {
        let domain = Domain {
            min_m: Vec3::zeros(),
            max_m: Vec3::new(1.0, 1.0, 2.0),
        };
        let mut rng = crate::scenario::distribution::SeededRng::new(5);
        let positions: Vec<Vec3> = (0..500)
            .map(|_| Vec3::new(rng.uniform(), rng.uniform(), 2.0 * rng.uniform()))
            .collect();
        let active: Vec<bool> = (0..500).map(|i| i % 7 != 0).collect();
        let cells = CellGrid::new(&domain, 0.15);
        let mut linked = NeighbourGrid::new(GridKind::LinkedList, cells.clone(), 500);
        let mut sorted = NeighbourGrid::new(GridKind::Sorted, cells, 500);
        linked.build(&positions, &active);
        sorted.build(&positions, &active);
        let a = cell_sets(&linked, &positions);
        assert_eq!(a, cell_sets(&sorted, &positions));
        // Brute force: every active sphere within one cell edge is a candidate.
        for (i, x) in positions.iter().enumerate() {
            for (j, y) in positions.iter().enumerate() {
                if active[j] && (x - y).norm() < 0.15 {
                    assert!(a[i].contains(&j), "{j} missing near {i}");
                }
                if !active[j] {
                    assert!(!a[i].contains(&j));
                }
            }
        }
    }
}
