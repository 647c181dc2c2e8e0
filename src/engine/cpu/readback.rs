//! What the engine reads back besides the `Engine` trait: a dumped state's
//! series row, and the list counts, pairs, cells, springs and forces that
//! benchmarks and tests compare.

use super::neighbours::entry_pair;
use super::CpuEngine;
use crate::engine::Engine;
use crate::error::Result;
use crate::physics::sphere::Sphere;
use crate::physics::Vec3;
use crate::record::Sample;
use crate::scenario::Scenario;

impl CpuEngine {
    /// The `series.csv` row of a state another engine dumped (a reference
    /// code), so that every engine's series comes from this one code. Spheres
    /// absent from `present` were removed: discharged when the scenario has a
    /// removal plane, else lost. A dump holds no tangential springs, so
    /// `e_elastic_j` is the normal spring energy alone; contacts are the
    /// geometric overlaps of the dumped positions.
    pub fn sample_of_state(
        scenario: &Scenario,
        step: u64,
        present: &[(usize, Sphere)],
        walls_enabled: &[bool],
    ) -> Result<Sample> {
        let mut setup = scenario.clone();
        let mut seen = vec![false; setup.spheres.len()];
        for &(id, sphere) in present {
            setup.spheres[id] = sphere;
            seen[id] = true;
        }
        for (wall, &enabled) in setup.walls.iter_mut().zip(walls_enabled) {
            wall.enabled = enabled;
        }
        // Once per dumped sample: no memory check (a file read) each time.
        let mut engine = CpuEngine::build(&setup)?;
        for (id, _) in seen.iter().enumerate().filter(|(_, &seen)| !seen) {
            let i = engine.slot_of_id[id] as usize;
            engine.spheres.active[i] = false;
            if engine.discharge.is_some() {
                engine.removed_discharged_kg += engine.spheres.mass_kg[i];
            } else {
                engine.n_lost += 1;
            }
        }
        engine.remove_escaped();
        engine.setup_loads()?;
        engine.step_index = step;
        engine.sample()
    }

    /// Neighbour-list builds so far and listed partners per sphere (for
    /// benchmarks).
    pub fn neighbour_stats(&self) -> (u64, f64) {
        (self.neighbours.builds(), self.neighbours.mean_partners())
    }

    /// Sphere–sphere contacts as ids (i, j) with i < j, for tests of the
    /// grids.
    pub fn contact_pairs(&self) -> Vec<(usize, usize)> {
        let id = &self.spheres.id;
        let mut pairs = Vec::new();
        for slot in 0..id.len() {
            for (partner, _) in self.contacts_of(slot) {
                let (i, j) = (id[slot] as usize, id[partner] as usize);
                if i < j {
                    pairs.push((i, j));
                }
            }
        }
        pairs.sort_unstable();
        pairs
    }

    /// The partners that slot i touched at the last force pass, with each
    /// contact's spring seen from i.
    fn contacts_of(&self, i: usize) -> impl Iterator<Item = (usize, Vec3)> + '_ {
        let list = &self.neighbours;
        let pairs = list.partners_of(i).iter().zip(list.pairs_of(i));
        pairs
            .map(|(&j, &entry)| (j as usize, entry_pair(entry)))
            .filter(|&(_, (p, _))| self.pair_loads.touching.get(p) == Some(&true))
            .map(move |(j, (p, second))| {
                let spring = self.pair_shear_m[p];
                (j, if second { -spring } else { spring })
            })
    }

    /// Sphere ids per grid cell of the last build, sorted (for tests).
    pub fn cell_contents(&self) -> Vec<Vec<u32>> {
        let mut cells = self.neighbours.cell_contents();
        for cell in &mut cells {
            cell.iter_mut()
                .for_each(|slot| *slot = self.spheres.id[*slot as usize]);
            cell.sort_unstable();
        }
        cells
    }

    /// Each sphere's contact partners and tangential displacements, sorted
    /// by partner (for tests of the GPU twin).
    pub fn history_by_id(&self) -> Vec<Vec<(u32, Vec3)>> {
        let id = &self.spheres.id;
        self.slot_of_id
            .iter()
            .map(|&slot| {
                let contacts = self.contacts_of(slot as usize);
                let mut row: Vec<(u32, Vec3)> = contacts.map(|(j, s)| (id[j], s)).collect();
                row.sort_unstable_by_key(|(p, _)| *p);
                row
            })
            .collect()
    }

    /// Forces on every sphere, in id order (for tests).
    pub fn forces_n(&self) -> Vec<Vec3> {
        self.slot_of_id
            .iter()
            .map(|&slot| self.loads[slot as usize].force_n)
            .collect()
    }
}
