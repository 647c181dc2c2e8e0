//! The two neighbour structures find the same contacts as a brute-force
//! search, give the same forces, and the engine's result does not depend on
//! the number of worker threads.

mod common;

use std::collections::BTreeSet;

use talus::engine::cpu::CpuEngine;
use talus::engine::Engine;
use talus::scenario::{GridKind, Scenario};

fn brute_force_contacts(s: &Scenario) -> Vec<(usize, usize)> {
    let spheres: Vec<_> = s.spheres.iter().copied().enumerate().collect();
    common::overlapping_pairs(&spheres, 0.0).0
}

fn with_grid(s: &Scenario, grid: GridKind) -> Scenario {
    let mut s = s.clone();
    s.run.grid = grid;
    s
}

#[test]
fn both_grids_find_every_contact_of_an_overlapping_cloud() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = common::overlapping_cloud(dir.path());
    let expected = brute_force_contacts(&cloud);
    assert!(
        expected.len() > 2000,
        "the cloud should be dense: {} contacts",
        expected.len()
    );
    let linked = CpuEngine::new(&with_grid(&cloud, GridKind::LinkedList)).unwrap();
    let sorted = CpuEngine::new(&with_grid(&cloud, GridKind::Sorted)).unwrap();
    assert_eq!(linked.contact_pairs(), expected);
    assert_eq!(sorted.contact_pairs(), expected);

    // Same contacts, met in another order: forces equal to round-off.
    for (i, (a, b)) in linked.forces_n().iter().zip(sorted.forces_n()).enumerate() {
        let scale = a.norm().max(1e-12);
        assert!(
            (a - b).norm() <= 1e-12 * scale,
            "sphere {i}: {a:?} vs {b:?}"
        );
    }
}

fn run_with_threads(s: &Scenario, threads: usize) -> Vec<(usize, talus::physics::sphere::Sphere)> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    pool.install(|| {
        let mut engine = CpuEngine::new(s).unwrap();
        for _ in 0..s.run.steps {
            engine.step().unwrap();
        }
        engine.spheres().unwrap()
    })
}

#[test]
fn result_does_not_depend_on_the_thread_count() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = common::overlapping_cloud(dir.path());
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        let s = with_grid(&cloud, grid);
        let one = run_with_threads(&s, 1);
        let moved: BTreeSet<usize> = one
            .iter()
            .filter(|(id, sphere)| sphere.position_m != s.spheres[*id].position_m)
            .map(|(id, _)| *id)
            .collect();
        assert_eq!(moved.len(), one.len(), "every sphere moved");
        for threads in [2, 3] {
            assert!(
                run_with_threads(&s, threads) == one,
                "{} grid, {threads} threads",
                grid.name()
            );
        }
    }
}

/// The CPU engine's Verlet list misses no contact: after 0.3 s of the pour
/// (a bed forming, hundreds of list builds) the recorded contacts are
/// exactly the overlapping pairs of the positions, by brute force.
#[test]
fn the_verlet_list_misses_no_contact_while_a_bed_forms() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::bed_forming(dir.path());
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    let (recorded, spheres, builds) = pool.install(|| {
        let mut engine = CpuEngine::new(&s).unwrap();
        for _ in 0..s.run.steps {
            engine.step().unwrap();
        }
        let builds = engine.neighbour_stats().0;
        (engine.contact_pairs(), engine.spheres().unwrap(), builds)
    });
    assert!(builds > 10, "{builds} list builds");
    let (geometric, _) = common::overlapping_pairs(&spheres, 0.0);
    assert!(
        geometric.len() > 1000,
        "a bed: {} contacts",
        geometric.len()
    );
    assert_eq!(recorded, geometric, "{builds} list builds");
}
