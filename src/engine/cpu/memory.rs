//! The engine's memory: bytes per sphere and per scenario, and the refusal
//! of a scenario that would not fit in the memory available.

use super::forces::PairLoad;
use super::grid::NeighbourGrid;
use super::history::KeptContacts;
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
        let walls = scenario.walls.len().max(1) * std::mem::size_of::<Vec3>() + 8;
        let grid = NeighbourGrid::bytes(scenario.run.grid, 1, 0);
        // The Verlet list's length depends on the state: 12 partners, 6
        // pairs each with its load and spring, is a dense bed with the
        // default skin and a wide size range (the monodisperse settled bed
        // of tests/memory.rs lists 7.1; a pour in free fall about 2).
        let (partners, pairs) = (12, 6);
        let list = NeighbourList::bytes_per_sphere(partners);
        let pair_tables =
            pairs * (std::mem::size_of::<PairLoad>() + 1 + std::mem::size_of::<Vec3>());
        // A list build carries the springs over as kept contacts, one per
        // contact (a dense bed's 6, under the cap), twice while a re-sort
        // (order.rs) moves them, with its keys, order and inverse. (Left
        // out, the estimate fell 14 % below the peak allocated by building
        // the engine on a settled bed: tests/memory.rs.)
        let contacts = scenario.run.max_contacts_per_particle.min(6);
        let rebuild = 2 * KeptContacts::bytes_per_sphere(contacts) + 3 * 4;
        state + load + walls + grid + list + pair_tables + rebuild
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

/// `TALUS_CPU_MEMORY_AVAILABLE_BYTES`: the memory the check counts as
/// available, when less than Linux's MemAvailable, so that the refusal of
/// a scenario too large is tested with a small one (a scenario larger than
/// this machine's memory is tens of millions of spheres to generate).
pub const AVAILABLE_MEMORY_VARIABLE: &str = "TALUS_CPU_MEMORY_AVAILABLE_BYTES";

/// Refuses a scenario whose tables would not fit in the memory available
/// now (Linux: MemAvailable), saying how many spheres would.
pub(super) fn check_memory(scenario: &Scenario) -> Result<()> {
    let limit = match std::env::var(AVAILABLE_MEMORY_VARIABLE) {
        Err(_) => None,
        Ok(value) => Some(value.parse::<u64>().map_err(|_| Error::Resources {
            message: format!("{AVAILABLE_MEMORY_VARIABLE} = {value:?} is not a byte count"),
            fix: "give a whole number of bytes, or unset it".into(),
        })?),
    };
    let available = match (available_memory_bytes(), limit) {
        (Some(a), Some(l)) => a.min(l),
        (a, l) => match a.or(l) {
            Some(bytes) => bytes,
            None => return Ok(()),
        },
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
            fix: "use fewer spheres, or a machine with more memory".into(),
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
