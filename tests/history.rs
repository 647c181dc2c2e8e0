//! The tangential history, one table rewritten in place (cpu/history.rs;
//! shaders/contacts.wgsl compacts each row): whatever the slots do as
//! contacts end and begin, each contact's spring must stay the one its pair
//! built. Sphere i
//! and sphere j keep the spring of their contact in separate rows, laid out
//! by each one's own contacts, and the tangential law makes the two exact
//! opposites (normal, relative velocity and tangential displacement all
//! change sign from the other side). A spring left in the wrong slot, not
//! carried when an earlier contact of the row ends, or stale in a new
//! contact's slot breaks that symmetry.

mod common;

use std::collections::{BTreeMap, BTreeSet};

use talus::engine::cpu::CpuEngine;
use talus::engine::gpu::GpuEngine;
use talus::engine::Engine;
use talus::physics::walls::WallGeometry;
use talus::physics::Vec3;
use talus::scenario::{GridKind, Scenario};

/// Springs by contact (i, j), both orders, from `history_by_id` rows.
type Springs = BTreeMap<(u32, u32), Vec3>;

fn springs(rows: &[Vec<(u32, Vec3)>]) -> Springs {
    rows.iter()
        .enumerate()
        .flat_map(|(i, row)| row.iter().map(move |&(j, s)| ((i as u32, j), s)))
        .collect()
}

/// Checks that every contact is listed from both sides with opposite
/// springs (to `relative` of the larger, plus `absolute_m`); returns the
/// number of contacts with a spring of more than `absolute_m`.
fn check_opposite(springs: &Springs, relative: f64, absolute_m: f64, what: &str) -> usize {
    let mut loaded = 0;
    for (&(i, j), &s) in springs {
        let Some(&other) = springs.get(&(j, i)) else {
            panic!("{what}: sphere {i} lists {j}, which does not list it");
        };
        let bound = relative * s.norm().max(other.norm()) + absolute_m;
        assert!(
            (s + other).norm() <= bound,
            "{what}: contact {i}-{j} has springs {s:?} and {other:?} (bound {bound:e} m)"
        );
        loaded += (s.norm() > absolute_m) as usize;
    }
    loaded / 2
}

/// Steps the engine, checking the springs after every step; returns how
/// many times a sphere lost a contact while keeping another (the case
/// where the kept springs move to other slots) and how many loaded springs
/// were checked.
fn step_and_check<E: Engine>(
    engine: &mut E,
    history: impl Fn(&mut E) -> Vec<Vec<(u32, Vec3)>>,
    steps: usize,
    relative: f64,
    absolute_m: f64,
) -> (usize, usize) {
    let (mut compacted, mut loaded) = (0, 0);
    let mut before = history(engine);
    for step in 1..=steps {
        engine.step().unwrap();
        let after = history(engine);
        let what = format!("{} engine, step {step}", engine.name());
        loaded += check_opposite(&springs(&after), relative, absolute_m, &what);
        for (old, new) in before.iter().zip(&after) {
            let partners =
                |row: &Vec<(u32, Vec3)>| row.iter().map(|p| p.0).collect::<BTreeSet<_>>();
            let (old, new) = (partners(old), partners(new));
            let ended = old.difference(&new).count();
            compacted += (ended > 0 && old.intersection(&new).count() > 0) as usize;
        }
        before = after;
    }
    (compacted, loaded)
}

/// The cloud of deep overlaps flies apart: contacts end and begin at every
/// step, most spheres with several at once.
fn cloud(dir: &std::path::Path, grid: GridKind) -> Scenario {
    let mut s = common::overlapping_cloud(dir);
    s.run.grid = grid;
    s
}

/// The cloud in a GPU engine with each grid, or None without a GPU (the
/// test then skips).
fn gpu_clouds(dir: &std::path::Path) -> Option<Vec<(GridKind, Scenario, GpuEngine)>> {
    [GridKind::LinkedList, GridKind::Sorted]
        .into_iter()
        .map(|grid| {
            let s = cloud(dir, grid);
            common::gpu_engine(&s).map(|gpu| (grid, s, gpu))
        })
        .collect()
}

#[test]
fn each_contact_keeps_its_spring_as_the_cpu_rows_change() {
    let dir = tempfile::tempdir().unwrap();
    let s = cloud(dir.path(), GridKind::LinkedList);
    let mut cpu = CpuEngine::new(&s).unwrap();
    let history = |e: &mut CpuEngine| e.history_by_id();
    let (compacted, loaded) = step_and_check(&mut cpu, history, 30, 1e-9, 1e-15);
    // Floors that only make sure the test sees its case (the cloud gives
    // about 4100 and 54 000 here), not expected values.
    assert!(
        compacted > 500,
        "{compacted} rows lost a contact and kept another"
    );
    assert!(loaded > 10_000, "{loaded} loaded springs checked");
}

#[test]
fn each_contact_keeps_its_spring_as_the_gpu_rows_change() {
    let dir = tempfile::tempdir().unwrap();
    let Some(runs) = gpu_clouds(dir.path()) else {
        return;
    };
    for (grid, _, mut gpu) in runs {
        let history = |e: &mut GpuEngine| e.history_by_id().unwrap();
        // f32 springs, each side rounded on its own.
        let (compacted, loaded) = step_and_check(&mut gpu, history, 30, 1e-4, 1e-12);
        assert!(
            compacted > 500,
            "{} grid: {compacted} rows lost a contact and kept another",
            grid.name()
        );
        assert!(
            loaded > 10_000,
            "{} grid: {loaded} loaded springs checked",
            grid.name()
        );
    }
}

/// A GPU wall slot holds a spring only while its sphere touches that wall
/// (contacts.wgsl clears the slots of walls not touched, and skips that for
/// spheres that touched no wall at the last step). The cloud flies into the
/// box's walls, contacts begin and end; halfway one wall is switched off,
/// which must clear the springs of every sphere against it.
#[test]
fn a_gpu_wall_spring_lives_only_while_its_wall_is_touched() {
    let dir = tempfile::tempdir().unwrap();
    let Some(runs) = gpu_clouds(dir.path()) else {
        return;
    };
    for (grid, s, mut gpu) in runs {
        let walls: Vec<WallGeometry> = s.walls.iter().map(|w| w.geometry).collect();
        let (switched_off, switch_step) = (0, 15);
        let mut was_loaded = BTreeSet::new();
        let (mut loaded, mut ended) = (0, 0);
        for step in 1..=30 {
            if step == switch_step {
                gpu.set_wall_enabled(switched_off, false);
            }
            gpu.step().unwrap();
            let springs = gpu.wall_springs_by_id().unwrap();
            let mut now_loaded = BTreeSet::new();
            for (id, sphere) in gpu.spheres().unwrap() {
                for (w, wall) in walls.iter().enumerate() {
                    let spring = springs[id][w];
                    let off = w == switched_off && step >= switch_step;
                    // Clearly apart, whatever f32 rounding does at contact.
                    let reach = sphere.radius_m * (1.0 + 1e-5);
                    let apart = off || wall.proximity(&sphere.position_m, reach).is_none();
                    if spring != Vec3::zeros() {
                        assert!(
                            !apart,
                            "{} grid, step {step}: sphere {id} keeps spring {spring:?} of wall {w}, which it does not touch{}",
                            grid.name(),
                            if off { " (switched off)" } else { "" }
                        );
                        now_loaded.insert((id, w));
                    } else if apart && was_loaded.contains(&(id, w)) {
                        ended += 1;
                    }
                }
            }
            loaded += now_loaded.len();
            was_loaded = now_loaded;
        }
        // Coverage floors: springs were live, and contacts ended.
        assert!(
            loaded > 1000,
            "{} grid: {loaded} live wall springs",
            grid.name()
        );
        assert!(
            ended > 50,
            "{} grid: {ended} wall contacts ended",
            grid.name()
        );
        eprintln!(
            "{} grid: {loaded} live wall springs, {ended} ended",
            grid.name()
        );
    }
}
