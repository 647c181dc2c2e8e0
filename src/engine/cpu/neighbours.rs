//! Verlet neighbour list with a skin (as LIGGGHTS' `neighbor SKIN bin`):
//! each sphere keeps the spheres whose surfaces were within `skin_m` of its
//! own at the last build. Two spheres that are not listed cannot touch until
//! one of them has moved more than half the skin, so the list is rebuilt (by
//! binning in the uniform grid, cell = largest diameter + skin) only when some
//! sphere has. Between builds a step visits a handful of listed partners
//! instead of 27 cells — the search is what a step costs when contacts are
//! few (docs/cost-model.md, "Measurements behind code choices").
//!
//! Walls get the same treatment: a build notes, per sphere, the walls within
//! its radius plus the skin, and only those are tested until the next build
//! (walls do not move; events only switch them). In a pour most spheres are
//! far from every wall, and testing every face of the box for each is
//! wasted work.
//!
//! A skin of 0 rebuilds whenever anything moved: every step, like the grid
//! alone. Lists are built in the grid's fixed visiting order, so sums over a
//! sphere's contacts do not depend on the thread count.
//!
//! Each sphere lists all its partners (both sides of a pair), its later
//! partners (j > i) first, then its earlier ones, each part in build order.
//! The list numbers its pairs: pair p is an entry (i, j) with i < j in i's
//! row, the pairs of row i consecutive (`first_starts`), and both entries
//! of a pair carry its number (`pairs_of`). The force pass evaluates each
//! pair once, from its first sphere, and its second sphere adds the pair's
//! share in its row's order (cpu/forces.rs). With the later partners
//! first, a sphere's pairs are the head of its row and its shares the
//! tail: no loop tests j > i per entry (that test, unpredictable in build
//! order, was a third of a pour's mispredicted branches: callgrind, N =
//! 8000, docs/cost-model.md).

use rayon::prelude::*;

use super::grid::{CellGrid, NeighbourGrid};
use crate::engine::checkpoint::EngineState;
use crate::error::{Error, Result};
use crate::physics::walls::WallGeometry;
use crate::physics::Vec3;
use crate::scenario::{Domain, GridKind};

#[derive(Debug, Clone)]
pub struct NeighbourList {
    skin_m: f64,
    grid: NeighbourGrid,
    /// Sphere i's candidates are `partners[start[i]..start[i + 1]]`.
    start: Vec<u32>,
    partners: Vec<u32>,
    /// The pair of each entry of `partners` and the entry's side of it
    /// (`entry_pair`).
    pair_of: Vec<u32>,
    /// Sphere i is the first sphere of pairs `first_start[i]..first_start[i + 1]`.
    first_start: Vec<u32>,
    /// Positions at the last build, for the displacement test.
    built_at_m: Vec<Vec3>,
    walls: Vec<WallGeometry>,
    /// Bit w of sphere i: wall w was within reach of i at the last build.
    near_walls: Vec<u64>,
    built: bool,
    builds: u64,
}

impl NeighbourList {
    /// A list for `n_spheres` among `walls` (at most 64, see
    /// `scenario::MAX_WALL_SURFACES`).
    pub fn new(
        kind: GridKind,
        domain: &Domain,
        max_radius_m: f64,
        skin_m: f64,
        n_spheres: usize,
        walls: &[WallGeometry],
    ) -> Self {
        assert!(
            walls.len() <= 64,
            "scenario validation allows at most 64 walls"
        );
        let cells = CellGrid::new(domain, 2.0 * max_radius_m + skin_m);
        NeighbourList {
            skin_m,
            grid: NeighbourGrid::new(kind, cells, n_spheres),
            start: vec![0; n_spheres + 1],
            partners: Vec::new(),
            pair_of: Vec::new(),
            first_start: vec![0; n_spheres + 1],
            built_at_m: vec![Vec3::zeros(); n_spheres],
            walls: walls.to_vec(),
            near_walls: vec![0; n_spheres],
            built: false,
            builds: 0,
        }
    }

    /// Bytes per sphere beyond the grid: offsets, build positions, and
    /// `partners_per_sphere` listed partners with their pair numbers.
    pub fn bytes_per_sphere(partners_per_sphere: usize) -> usize {
        2 * 4 + std::mem::size_of::<Vec3>() + 8 + 2 * 4 * partners_per_sphere
    }

    pub fn n_spheres(&self) -> usize {
        self.built_at_m.len()
    }

    /// Listed pairs (each once).
    pub fn n_pairs(&self) -> usize {
        self.first_start[self.n_spheres()] as usize
    }

    /// How many times the list was built (for benchmarks and tests).
    pub fn builds(&self) -> u64 {
        self.builds
    }

    /// Listed partners per sphere, on average over all spheres.
    pub fn mean_partners(&self) -> f64 {
        self.partners.len() as f64 / self.built_at_m.len().max(1) as f64
    }

    /// Rebuilds the list if it is not valid for these positions any more.
    pub fn update(&mut self, positions: &[Vec3], radii: &[f64], active: &[bool]) {
        if self.needs_build(positions, active) {
            self.build(positions, radii, active);
        }
    }

    /// Whether the list is not valid for these positions any more (never
    /// built, invalidated, or some active sphere moved past half the skin).
    pub fn needs_build(&self, positions: &[Vec3], active: &[bool]) -> bool {
        !self.built || self.moved_past_half_skin(positions, active)
    }

    /// Forgets the list, so the next `update` rebuilds it (after spheres
    /// were placed by hand, or moved to other slots).
    pub fn invalidate(&mut self) {
        self.built = false;
    }

    fn moved_past_half_skin(&self, positions: &[Vec3], active: &[bool]) -> bool {
        (0..positions.len())
            .into_par_iter()
            .any(|i| active[i] && self.outgrown_by(i, &positions[i]))
    }

    /// Whether the list is not valid for sphere `i` at `x` (never built, or
    /// `i` moved more than half the skin since): for engines that test each
    /// sphere in a pass of their own and then call `build`.
    pub fn outgrown_by(&self, i: usize, x: &Vec3) -> bool {
        let (built_at, half_skin_sq, unbuilt) = self.half_skin_test();
        unbuilt || (x - built_at[i]).norm_squared() > half_skin_sq
    }

    /// The test of `outgrown_by`, for passes over every sphere: the build
    /// position of each slot, the squared half skin, and whether the list
    /// was never built (then every sphere has outgrown it).
    pub fn half_skin_test(&self) -> (&[Vec3], f64, bool) {
        (
            &self.built_at_m,
            0.25 * self.skin_m * self.skin_m,
            !self.built,
        )
    }

    pub fn build(&mut self, positions: &[Vec3], radii: &[f64], active: &[bool]) {
        self.grid.build(positions, active);
        let grid = &self.grid;
        let skin = self.skin_m;
        // One list per block of spheres (not per sphere: an allocation
        // each), joined in block order.
        const BLOCK: usize = 256;
        let n = positions.len();
        let blocks: Vec<(Vec<u32>, Vec<u32>)> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let (mut partners, mut counts) = (Vec::new(), Vec::new());
                let mut row = Vec::new();
                for i in b * BLOCK..((b + 1) * BLOCK).min(n) {
                    let before = partners.len();
                    if active[i] {
                        let x = &positions[i];
                        grid.for_each_candidate(x, |j| {
                            let reach = radii[i] + radii[j] + skin;
                            if j != i && (x - positions[j]).norm_squared() < reach * reach {
                                partners.push(j as u32);
                            }
                        });
                        later_partners_first(i, &mut partners[before..], &mut row);
                    }
                    counts.push((partners.len() - before) as u32);
                }
                (partners, counts)
            })
            .collect();
        self.partners.clear();
        self.start[0] = 0;
        let mut i = 0;
        for (partners, counts) in &blocks {
            self.partners.extend_from_slice(partners);
            for &count in counts {
                self.start[i + 1] = self.start[i] + count;
                i += 1;
            }
        }
        self.built_at_m.copy_from_slice(positions);
        let symmetric = self.number_pairs();
        debug_assert!(symmetric, "a built list lists both sides of each pair");
        self.note_near_walls(radii);
        self.built = true;
        self.builds += 1;
    }

    /// Numbers the pairs (`first_start`, `pair_of`) of rows whose later
    /// partners come first. False if some entry (i, j) has no entry (j, i):
    /// not a list this type builds.
    fn number_pairs(&mut self) -> bool {
        let n = self.n_spheres();
        let firsts: Vec<u32> = (0..n)
            .into_par_iter()
            .map(|i| self.partners_of(i).partition_point(|&j| j as usize > i) as u32)
            .collect();
        for (i, count) in firsts.iter().enumerate() {
            self.first_start[i + 1] = self.first_start[i] + count;
        }
        let mut pair_of = std::mem::take(&mut self.pair_of);
        pair_of.resize(self.partners.len(), 0);
        let list = &*self;
        let rows = split_rows(&mut pair_of, &self.start);
        let symmetric = rows.into_par_iter().enumerate().all(|(i, row)| {
            let mut next_first = list.first_start[i];
            for (pair, &j) in row.iter_mut().zip(list.partners_of(i)) {
                let j = j as usize;
                if j > i {
                    *pair = next_first << 1;
                    next_first += 1;
                    continue;
                }
                // Entry (j, i) is a first entry of row j: its place among them.
                let Some(k) = list
                    .second_partners(j)
                    .iter()
                    .position(|&p| p as usize == i)
                else {
                    return false;
                };
                *pair = (list.first_start[j] + k as u32) << 1 | 1;
            }
            true
        });
        self.pair_of = pair_of;
        symmetric
    }

    /// After `number_pairs`, which finds each tail entry's pair: whether
    /// every pair is named by exactly one tail entry (a head entry whose
    /// second sphere does not list it back would get no second share). A
    /// build lists both sides by construction; a checkpoint is checked.
    fn each_pair_listed_from_both_sides_once(&self) -> bool {
        let mut named = vec![false; self.n_pairs()];
        for i in 0..self.n_spheres() {
            let firsts = self.second_partners(i).len();
            for &entry in &self.pairs_of(i)[firsts..] {
                if std::mem::replace(&mut named[entry_pair(entry).0], true) {
                    return false;
                }
            }
        }
        named.iter().all(|&n| n)
    }

    /// The partners of sphere i that come after it (the second spheres of
    /// its pairs, `first_starts()[i]..` in order): the head of its row.
    pub fn second_partners(&self, i: usize) -> &[u32] {
        let pairs = (self.first_start[i + 1] - self.first_start[i]) as usize;
        &self.partners_of(i)[..pairs]
    }

    /// Walls within a sphere's radius plus the skin of where it was at the
    /// build: it moves less than half the skin before the next one, so no
    /// other wall can reach it.
    fn note_near_walls(&mut self, radii: &[f64]) {
        let (walls, skin) = (&self.walls, self.skin_m);
        (&mut self.near_walls, &self.built_at_m, radii)
            .into_par_iter()
            .for_each(|(bits, x, &r)| {
                *bits = walls
                    .iter()
                    .enumerate()
                    .filter(|(_, wall)| wall.proximity(x, r + skin).is_some())
                    .fold(0, |bits, (w, _)| bits | 1 << w);
            });
    }

    /// Bit w is set if wall w may touch sphere i before the next build.
    pub fn near_walls(&self, i: usize) -> u64 {
        self.near_walls[i]
    }

    /// `near_walls` of each slot in `slots`.
    pub fn near_walls_of(&self, slots: std::ops::Range<usize>) -> &[u64] {
        &self.near_walls[slots]
    }

    /// Sphere i's listed partners, its later ones first, each part in build
    /// order (some may have been removed since: callers check `active`).
    pub fn partners_of(&self, i: usize) -> &[u32] {
        &self.partners[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// The pair of each of `partners_of(i)` and i's side of it, coded (see
    /// `entry_pair`).
    pub fn pairs_of(&self, i: usize) -> &[u32] {
        &self.pair_of[self.start[i] as usize..self.start[i + 1] as usize]
    }

    /// Sphere i is the first sphere of pairs `first_starts()[i]..first_starts()[i + 1]`.
    pub fn first_starts(&self) -> &[u32] {
        &self.first_start
    }

    /// Every row's `partners_of`, row after row (see `row_starts`).
    pub fn all_partners(&self) -> &[u32] {
        &self.partners
    }

    /// Where each sphere's row starts in `all_partners`.
    pub fn row_starts(&self) -> &[u32] {
        &self.start
    }

    /// Adds the list (not the grid, rebuilt with the next list) to a
    /// checkpoint.
    pub fn save(&self, state: &mut EngineState) {
        state.put_u32s("neighbour_start", &self.start);
        state.put_u32s("neighbour_partners", &self.partners);
        state.put_vec3s("neighbour_built_at_m", &self.built_at_m);
        state.put_u32s("neighbour_built", &[self.built as u32]);
        // The count decides which builds re-sort the spheres (`dem_step`).
        let builds = [self.builds as u32, (self.builds >> 32) as u32];
        state.put_u32s("neighbour_builds", &builds);
    }

    /// The list of a checkpoint; `radii` in the checkpoint's slot order.
    pub fn restore(&mut self, state: &EngineState, n_spheres: usize, radii: &[f64]) -> Result<()> {
        let start = state.u32s("neighbour_start", Some(n_spheres + 1))?;
        let partners = state.u32s("neighbour_partners", None)?;
        let consistent = start[0] == 0
            && start.windows(2).all(|w| w[0] <= w[1])
            && start[n_spheres] as usize == partners.len()
            && partners.iter().all(|&j| (j as usize) < n_spheres);
        if !consistent {
            return Err(Error::Simulation {
                time_s: 0.0,
                message: "the checkpoint's neighbour list is inconsistent".into(),
                fix: "start the run again".into(),
            });
        }
        self.start = start;
        self.partners = partners;
        // A checkpoint of an engine that kept its rows in build order.
        let mut row = Vec::new();
        for i in 0..n_spheres {
            let (from, to) = (self.start[i] as usize, self.start[i + 1] as usize);
            later_partners_first(i, &mut self.partners[from..to], &mut row);
        }
        if !self.number_pairs() || !self.each_pair_listed_from_both_sides_once() {
            return Err(Error::Simulation {
                time_s: 0.0,
                message:
                    "the checkpoint's neighbour list lists a pair from one side only, or twice"
                        .into(),
                fix: "start the run again".into(),
            });
        }
        self.built_at_m = state.vec3s("neighbour_built_at_m", n_spheres)?;
        self.built = state.u32s("neighbour_built", Some(1))?[0] != 0;
        let builds = state.u32s("neighbour_builds", Some(2))?;
        self.builds = builds[0] as u64 | (builds[1] as u64) << 32;
        self.note_near_walls(radii);
        Ok(())
    }

    /// The cells the list is binned in.
    pub fn cells(&self) -> &CellGrid {
        &self.grid.cells
    }

    /// Sphere slots per grid cell of the last build (for tests).
    pub fn cell_contents(&self) -> Vec<Vec<u32>> {
        self.grid.cell_contents()
    }
}

/// The pair an entry of `pairs_of` names, and whether the entry's sphere
/// is the pair's second (the later slot): pair p as 2p, or 2p + 1 from the
/// second sphere, so that a pass summing a sphere's pairs need not read its
/// partners. (Fewer than 2^31 pairs: 200 GB of pair tables.)
#[inline]
pub fn entry_pair(entry: u32) -> (usize, bool) {
    ((entry >> 1) as usize, entry & 1 == 1)
}

/// Reorders sphere i's row: its later partners (j > i) first, then the
/// earlier ones, each part in its order (`scratch` holds the row meanwhile).
fn later_partners_first(i: usize, row: &mut [u32], scratch: &mut Vec<u32>) {
    scratch.clear();
    scratch.extend(row.iter().filter(|&&j| j as usize > i));
    scratch.extend(row.iter().filter(|&&j| j as usize <= i));
    row.copy_from_slice(scratch);
}

/// `values` cut into rows: row i is `values[start[i]..start[i + 1]]`
/// (`start` as in a compressed row table).
pub fn split_rows<'a, T>(values: &'a mut [T], start: &[u32]) -> Vec<&'a mut [T]> {
    let mut rows = Vec::with_capacity(start.len().saturating_sub(1));
    let mut rest = values;
    for w in start.windows(2) {
        let (row, tail) = std::mem::take(&mut rest).split_at_mut((w[1] - w[0]) as usize);
        rows.push(row);
        rest = tail;
    }
    rows
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::distribution::SeededRng;

    /// The unit box, and `n` spheres of radii in `radii_m` placed at random
    /// in it (overlaps allowed).
    fn random_spheres(seed: u64, n: usize, radii_m: (f64, f64)) -> (Domain, Vec<Vec3>, Vec<f64>) {
        let domain = Domain {
            min_m: Vec3::zeros(),
            max_m: Vec3::new(1.0, 1.0, 1.0),
        };
        let mut rng = SeededRng::new(seed);
        let positions = (0..n)
            .map(|_| Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()))
            .collect();
        let (r_min, r_max) = radii_m;
        let radii = (0..n)
            .map(|_| r_min + (r_max - r_min) * rng.uniform())
            .collect();
        (domain, positions, radii)
    }

    #[test]
    fn lists_every_pair_within_the_skin_and_rebuilds_only_past_half_of_it() {
        let n = 400;
        let (domain, mut positions, radii) = random_spheres(3, n, (0.02, 0.05));
        let active: Vec<bool> = (0..n).map(|i| i % 9 != 0).collect();
        let skin = 0.02;
        let mut list = NeighbourList::new(GridKind::Sorted, &domain, 0.05, skin, n, &[]);
        list.update(&positions, &radii, &active);
        for i in (0..n).filter(|&i| active[i]) {
            let listed = list.partners_of(i);
            for j in (0..n).filter(|&j| j != i) {
                let gap = (positions[i] - positions[j]).norm() - radii[i] - radii[j];
                let expected = active[j] && gap < skin;
                assert_eq!(listed.contains(&(j as u32)), expected, "{i}-{j} gap {gap}");
            }
        }
        assert_eq!(list.builds(), 1);
        // Just under half the skin: the old list stays.
        positions[1].x += 0.49 * skin;
        list.update(&positions, &radii, &active);
        assert_eq!(list.builds(), 1);
        positions[1].x += 0.02 * skin;
        list.update(&positions, &radii, &active);
        assert_eq!(list.builds(), 2);
        // A checkpoint keeps the list and the count of builds (which
        // decides the engine's re-sorts).
        let mut state = EngineState {
            meta: serde_json::Value::Null,
            blobs: Vec::new(),
        };
        list.save(&mut state);
        let mut restored = NeighbourList::new(GridKind::Sorted, &domain, 0.05, skin, n, &[]);
        restored.update(&positions, &radii, &active);
        restored.restore(&state, n, &radii).unwrap();
        assert_eq!(restored.builds(), 2);
        assert!((0..n).all(|i| restored.partners_of(i) == list.partners_of(i)));
    }

    /// Each row holds its later partners first, and they are its pairs in
    /// order; each earlier partner's entry names the pair in that partner's
    /// row.
    fn assert_numbered(list: &NeighbourList) {
        for i in 0..list.n_spheres() {
            let (row, pairs) = (list.partners_of(i), list.pairs_of(i));
            let firsts = list.second_partners(i).len();
            assert!(
                row[..firsts].iter().all(|&j| j as usize > i),
                "row {i}: {row:?}"
            );
            assert!(
                row[firsts..].iter().all(|&j| (j as usize) < i),
                "row {i}: {row:?}"
            );
            for (e, (&j, &entry)) in row.iter().zip(pairs).enumerate() {
                let (p, second) = entry_pair(entry);
                let (first, first_start) = if e < firsts {
                    (i, list.first_starts()[i] as usize)
                } else {
                    (j as usize, list.first_starts()[j as usize] as usize)
                };
                assert_eq!(second, e >= firsts, "row {i}, entry {e}");
                let other = list.second_partners(first)[p - first_start] as usize;
                assert_eq!(
                    other,
                    if second { i } else { j as usize },
                    "row {i}, entry {e}"
                );
            }
        }
    }

    #[test]
    fn numbers_each_pair_from_the_head_of_its_first_spheres_row() {
        let n = 300;
        let (domain, positions, radii) = random_spheres(5, n, (0.03, 0.06));
        let mut list = NeighbourList::new(GridKind::LinkedList, &domain, 0.06, 0.03, n, &[]);
        list.update(&positions, &radii, &vec![true; n]);
        assert!(list.n_pairs() > n / 2, "{} pairs", list.n_pairs());
        assert_numbered(&list);
        // A checkpoint whose rows are in another order (an engine that kept
        // them in build order) is restored with its later partners first.
        let mut state = EngineState {
            meta: serde_json::Value::Null,
            blobs: Vec::new(),
        };
        let mut shuffled = list.clone();
        for i in 0..n {
            let (from, to) = (shuffled.start[i] as usize, shuffled.start[i + 1] as usize);
            shuffled.partners[from..to].reverse();
        }
        shuffled.save(&mut state);
        let mut restored = NeighbourList::new(GridKind::LinkedList, &domain, 0.06, 0.03, n, &[]);
        restored.restore(&state, n, &radii).unwrap();
        assert_numbered(&restored);
        assert_eq!(restored.n_pairs(), list.n_pairs());

        // Checkpoints whose lists this type never builds are refused: a
        // pair listed from its first sphere only (its second sphere would
        // get no share), a pair listed twice from both sides, rows that do
        // not start at the first entry.
        let saved = |edit: &dyn Fn(&mut NeighbourList)| {
            let mut edited = list.clone();
            edit(&mut edited);
            let mut state = EngineState {
                meta: serde_json::Value::Null,
                blobs: Vec::new(),
            };
            edited.save(&mut state);
            state
        };
        let insert = |l: &mut NeighbourList, i: usize, j: usize| {
            let at = l.start[i + 1] as usize;
            l.partners.insert(at, j as u32);
            l.start[i + 1..].iter_mut().for_each(|s| *s += 1);
        };
        let i = (0..n)
            .find(|&i| !list.second_partners(i).is_empty())
            .unwrap();
        let j = list.second_partners(i)[0] as usize;
        let stranger = (i + 1..n)
            .find(|&k| !list.partners_of(i).contains(&(k as u32)))
            .unwrap();
        let one_sided = saved(&|l| insert(l, i, stranger));
        let twice = saved(&|l| {
            insert(l, i, j);
            insert(l, j, i);
        });
        let shifted = saved(&|l| l.start[0] = 1);
        for (what, state) in [
            ("one-sided", one_sided),
            ("twice", twice),
            ("shifted", shifted),
        ] {
            let mut restored =
                NeighbourList::new(GridKind::LinkedList, &domain, 0.06, 0.03, n, &[]);
            assert!(restored.restore(&state, n, &radii).is_err(), "{what}");
        }
    }

    #[test]
    fn notes_every_wall_a_sphere_can_reach_before_the_next_build() {
        let domain = Domain {
            min_m: Vec3::zeros(),
            max_m: Vec3::new(1.0, 1.0, 1.0),
        };
        let walls = [
            WallGeometry::HalfSpace {
                point_m: Vec3::new(0.0, 0.0, 0.1),
                normal: Vec3::new(0.0, 0.0, 1.0),
            },
            WallGeometry::HalfSpace {
                point_m: Vec3::new(0.9, 0.0, 0.0),
                normal: Vec3::new(-1.0, 0.0, 0.0),
            },
        ];
        let mut rng = SeededRng::new(8);
        let n = 2000;
        let positions: Vec<Vec3> = (0..n)
            .map(|_| Vec3::new(rng.uniform(), rng.uniform(), rng.uniform()))
            .collect();
        let radii = vec![0.01; n];
        let skin = 0.05;
        let mut list = NeighbourList::new(GridKind::LinkedList, &domain, 0.01, skin, n, &walls);
        list.update(&positions, &radii, &vec![true; n]);
        let (mut reachable, mut noted) = (0, 0);
        for i in 0..n {
            for (w, wall) in walls.iter().enumerate() {
                let bit = list.near_walls(i) & (1 << w) != 0;
                noted += bit as usize;
                // Moved by just under half the skin straight at the wall.
                let Some(p) = wall.proximity(&positions[i], 1.0) else {
                    continue;
                };
                let moved = positions[i] - 0.499 * skin * p.normal;
                if wall.proximity(&moved, radii[i]).is_some() {
                    reachable += 1;
                    assert!(bit, "sphere {i} can reach wall {w} but it is not noted");
                }
            }
        }
        // Both kinds occur, and far spheres are left out.
        assert!(
            reachable > 50 && noted < n / 2,
            "{reachable} reachable, {noted} noted"
        );
    }
}
