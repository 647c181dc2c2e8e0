//! The engine's memory: bytes per sphere and per scenario, and the refusal
//! of a scenario that would not fit in the memory available.

use super::grid::NeighbourGrid;
use super::history::ContactHistory;
use super::neighbours::NeighbourList;
use super::{CpuEngine, Load};
use crate::error::{Error, Result};
use crate::physics::Vec3;
use crate::scenario::Scenario;

impl CpuEngine {
    /// Bytes the engine holds per sphere, for memory estimates.
    pub fn bytes_per_sphere(scenario: &Scenario) -> usize {
        // State (with the active flag, material, id and slot), and one
        // table at a time re-sorted.
        let state = std::mem::size_of::<Vec3>() * 4 + std::mem::size_of::<f64>() * 4 + 1 + 1 + 8;
        let load = std::mem::size_of::<Load>();
        let history = ContactHistory::bytes_per_sphere(scenario.run.max_contacts_per_particle);
        let walls = scenario.walls.len().max(1) * std::mem::size_of::<Vec3>() + 8;
        let grid = NeighbourGrid::bytes(scenario.run.grid, 1, 0);
        // The Verlet list's length depends on the state: 16 partners is a
        // dense bed with the default skin (a pour in free fall lists ~2).
        let list = NeighbourList::bytes_per_sphere(16);
        // A re-sort by cell (order.rs) copies one table at a time besides
        // its keys, order and inverse: at most the wall springs' rows or
        // the history's used slots, all of them in the worst case. (Left
        // out, the estimate fell 14 % below the peak allocated by building
        // the engine on a settled bed: tests/memory.rs.)
        let wall_rows = scenario.walls.len().max(1) * std::mem::size_of::<Vec3>();
        let history_rows = scenario.run.max_contacts_per_particle
            * (std::mem::size_of::<u32>() + std::mem::size_of::<Vec3>());
        let reorder = wall_rows.max(history_rows) + 3 * 4;
        state + load + history + walls + grid + list + reorder
    }

    /// Bytes the engine's tables take for the scenario: every sphere's rows
    /// and the neighbour grid's cell tables (for `check` and the memory check).
    pub fn memory_bytes(scenario: &Scenario) -> u64 {
        let per_sphere = Self::bytes_per_sphere(scenario) as u64;
        let cells = crate::scenario::cells::cell_count(
            &scenario.domain.min_m,
            &scenario.domain.max_m,
            2.0 * scenario.max_radius_m() + scenario.run.neighbour_skin_m,
        ) as u64;
        per_sphere
            .saturating_mul(scenario.spheres.len() as u64)
            .saturating_add(cells.saturating_mul(crate::scenario::cells::BYTES_PER_CELL))
    }
}

/// Refuses a scenario whose tables would not fit in the memory available
/// now (Linux: MemAvailable), saying how many spheres would.
pub(super) fn check_memory(scenario: &Scenario) -> Result<()> {
    let Some(available) = available_memory_bytes() else {
        return Ok(());
    };
    let per_sphere = CpuEngine::bytes_per_sphere(scenario) as u64;
    let needed = CpuEngine::memory_bytes(scenario);
    if needed > available {
        let spheres_bytes = per_sphere.saturating_mul(scenario.spheres.len() as u64);
        return Err(Error::Resources {
            message: format!(
                "the CPU engine needs about {:.1} GiB for {} spheres ({per_sphere} B each) and {:.1} GiB of grid cells, {:.1} GiB are available: about {} spheres fit",
                needed as f64 / (1u64 << 30) as f64,
                scenario.spheres.len(),
                needed.saturating_sub(spheres_bytes) as f64 / (1u64 << 30) as f64,
                available as f64 / (1u64 << 30) as f64,
                available.saturating_sub(needed - spheres_bytes) / per_sphere.max(1)
            ),
            fix: "use fewer spheres, or fewer contact slots (run.max_contacts_per_particle)".into(),
        });
    }
    Ok(())
}

fn available_memory_bytes() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}
