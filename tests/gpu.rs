//! The GPU engine against its CPU twin, kernel by kernel, and against the
//! same physics checks. Runs on whatever adapter wgpu finds (lavapipe in
//! CI); skips without one unless TALUS_REQUIRE_GPU=1.

mod common;

use std::collections::BTreeSet;
use std::process::Command;

use talus::engine::cpu::CpuEngine;
use talus::engine::gpu::buffers::storage;
use talus::engine::gpu::prefix_sum::{exclusive_scan, WgPrefixSum};
use talus::engine::Engine;
use talus::physics::contact::{self, Body};
use talus::physics::law::ContactLaw;
use talus::physics::Vec3;
use talus::scenario::distribution::SeededRng;
use talus::scenario::{sphere_mass_kg, GridKind, Scenario};

fn with_grid(s: &Scenario, grid: GridKind) -> Scenario {
    let mut s = s.clone();
    s.run.grid = grid;
    s
}

fn mean_radius(s: &Scenario) -> f64 {
    s.spheres.iter().map(|x| x.radius_m).sum::<f64>() / s.spheres.len() as f64
}

#[test]
fn prefix_sum_matches_the_cpu_scan() {
    let Some(ctx) = common::gpu() else { return };
    let mut rng = SeededRng::new(4);
    for len in [1usize, 7, 256, 257, 1000, 70_000] {
        let patterns: [Vec<u32>; 3] = [
            vec![1; len],
            (0..len as u32).collect(),
            (0..len).map(|_| (rng.uniform() * 100.0) as u32).collect(),
        ];
        for values in patterns {
            let buffer = storage(&ctx, "scan test", &values);
            let scan = WgPrefixSum::new(&ctx, &buffer, len as u32).unwrap();
            let mut encoder = ctx.device.create_command_encoder(&Default::default());
            {
                let mut pass = encoder.begin_compute_pass(&Default::default());
                scan.dispatch(&mut pass);
            }
            ctx.queue.submit([encoder.finish()]);
            let bytes = ctx.read(&[(&buffer, 4 * len as u64)]).unwrap().remove(0);
            let gpu: Vec<u32> = bytemuck::pod_collect_to_vec(&bytes);
            assert_eq!(gpu, exclusive_scan(&values), "length {len}");
        }
    }
}

#[test]
fn grid_contents_match_the_cpu_grid_as_sets_per_cell() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = common::overlapping_cloud(dir.path());
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        let mut s = with_grid(&cloud, grid);
        // The GPU grid's cell is the largest diameter; the CPU's grows by
        // its Verlet skin.
        s.run.neighbour_skin_m = 0.0;
        let Some(mut gpu) = common::gpu_engine(&s) else {
            return;
        };
        let cpu = CpuEngine::new(&s).unwrap();
        assert_eq!(
            gpu.cell_contents().unwrap(),
            cpu.cell_contents(),
            "{} grid",
            grid.name()
        );
        assert_eq!(
            gpu.contact_pairs().unwrap(),
            cpu.contact_pairs(),
            "{} grid",
            grid.name()
        );
    }
}

/// ε of f32 round-to-nearest.
const EPS: f64 = f32::EPSILON as f64 / 2.0;

/// How far f32 can move a Hertz contact force F(δ) = 4/3 E* √R* δ^1.5 whose
/// overlap is known to ±`eps_delta` and whose normal to ±`eps_delta`/`d`:
/// F(δ + ε_δ) − F(δ), plus F ε_δ/d, plus 32 ε F for the formula's own
/// dozen roundings.
fn hertz_error_bound(e_star: f64, r_eff: f64, overlap: f64, eps_delta: f64, d: f64) -> f64 {
    let hertz = |delta: f64| 4.0 / 3.0 * e_star * r_eff.sqrt() * delta.powf(1.5);
    let f = hertz(overlap);
    hertz(overlap + eps_delta) - f + f * (eps_delta / d + 32.0 * EPS)
}

/// The largest force error f32 allows on each sphere of a resting scenario.
/// Between spheres, the overlap r_i + r_j − |x_i − x_j| is formed from
/// offsets of at most half a cell from cell centres (common.wgsl), so it is
/// off by at most ε_δ = 16 ε (r_i + r_j + cell). Against walls, distances
/// come from absolute f32 coordinates, off by 8 ε × (largest coordinate).
fn force_bounds(s: &Scenario) -> Vec<f64> {
    let material = |k: usize| s.sphere_materials[k] as usize;
    let body = |k: usize| {
        let x = &s.spheres[k];
        Body {
            position_m: x.position_m,
            velocity_m_s: x.velocity_m_s,
            angular_velocity_rad_s: x.angular_velocity_rad_s,
            radius_m: x.radius_m,
            mass_kg: s.mass_kg(k),
        }
    };
    let cell_m = 2.0 * s.max_radius_m();
    let extent = s.domain.min_m.abs().max().max(s.domain.max_m.abs().max());
    (0..s.spheres.len())
        .map(|i| {
            let me = body(i);
            let mut bound = 4.0 * EPS * me.mass_kg * s.gravity_m_s2.norm();
            for j in (0..s.spheres.len()).filter(|&j| j != i) {
                if let Some(c) = contact::sphere_sphere(&me, &body(j)) {
                    let eps_delta = 16.0 * EPS * (me.radius_m + s.spheres[j].radius_m + cell_m);
                    let d = me.radius_m + s.spheres[j].radius_m - c.overlap_m;
                    bound += hertz_error_bound(
                        s.sphere_pair(material(i), material(j)).effective_youngs_pa,
                        c.effective_radius_m,
                        c.overlap_m,
                        eps_delta,
                        d,
                    );
                }
            }
            for wall in s.walls.iter().filter(|w| w.enabled) {
                if let Some(p) = wall.geometry.proximity(&me.position_m, me.radius_m) {
                    let wp = wall.pairs[material(i)];
                    let overlap = me.radius_m - p.distance_m;
                    // Box faces have exact axis normals: no direction error.
                    bound += hertz_error_bound(
                        wp.effective_youngs_pa,
                        me.radius_m,
                        overlap,
                        8.0 * EPS * extent,
                        f64::INFINITY,
                    );
                }
            }
            bound
        })
        .collect()
}

#[test]
fn forces_on_an_overlapping_cloud_match_within_f32_round_off() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::overlapping_cloud(dir.path());
    assert!(matches!(
        s.run.model,
        talus::scenario::Model::Dem(ContactLaw::HertzMindlin)
    ));
    assert!(
        s.spheres.iter().all(|x| x.velocity_m_s == Vec3::zeros()),
        "at rest: no damping terms"
    );
    let Some(mut gpu) = common::gpu_engine(&s) else {
        return;
    };
    let cpu = CpuEngine::new(&s).unwrap();
    let (gpu_forces, cpu_forces) = (gpu.forces_n().unwrap(), cpu.forces_n());
    let mut worst: f64 = 0.0;
    for (i, bound) in force_bounds(&s).into_iter().enumerate() {
        let error = (gpu_forces[i] - cpu_forces[i]).norm();
        assert!(
            error <= bound,
            "sphere {i}: GPU {:?}, CPU {:?}, error {error:e} > bound {bound:e}",
            gpu_forces[i],
            cpu_forces[i]
        );
        worst = worst.max(error / bound);
    }
    eprintln!("largest force error: {worst:.3} of its f32 bound");
}

/// After one step, the tangential history (built in that step, then moved
/// between slots by the sorted grid's reorder) names the same partners as
/// the CPU engine's, with the same spring displacements. The displacement
/// is dt times the relative tangential velocity, which after the first half
/// kick is dt/2 times the accelerations: each sphere's velocity is off by at
/// most dt/2 × (its force bound)/m, so the displacement by dt times the sum
/// of both spheres' bounds, plus f32 round-off of the displacement itself.
#[test]
fn tangential_history_after_a_step_matches_with_either_grid() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = common::overlapping_cloud(dir.path());
    let bounds = force_bounds(&cloud);
    let dt = cloud.run.dt_s;
    let mass = |k: usize| cloud.mass_kg(k);
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        let s = with_grid(&cloud, grid);
        let Some(mut gpu) = common::gpu_engine(&s) else {
            return;
        };
        let mut cpu = CpuEngine::new(&s).unwrap();
        gpu.step().unwrap();
        cpu.step().unwrap();
        let (g, c) = (gpu.history_by_id().unwrap(), cpu.history_by_id());
        let mut compared = 0;
        for i in 0..s.spheres.len() {
            let partners = |row: &Vec<(u32, Vec3)>| row.iter().map(|(p, _)| *p).collect::<Vec<_>>();
            assert_eq!(
                partners(&g[i]),
                partners(&c[i]),
                "{} grid, sphere {i}",
                grid.name()
            );
            for ((j, gs), (_, cs)) in g[i].iter().zip(&c[i]) {
                let j = *j as usize;
                let velocity_bound = 0.5 * dt * (bounds[i] / mass(i) + bounds[j] / mass(j));
                let bound = dt * velocity_bound + 8.0 * EPS * cs.norm();
                assert!(
                    (gs - cs).norm() <= bound,
                    "{} grid, contact {i}-{j}: {gs:?} vs {cs:?}, bound {bound:e}",
                    grid.name()
                );
                compared += 1;
            }
        }
        assert!(compared > 2000, "{compared} contacts compared");
    }
}

/// `texels`: the state texels on or off (None: as the device chooses).
fn max_position_difference(s: &Scenario, steps: u64, texels: Option<bool>) -> Option<f64> {
    let mut gpu = match texels {
        Some(on) => common::gpu_engine_with_texels(s, on)?,
        None => common::gpu_engine(s)?,
    };
    let mut cpu = CpuEngine::new(s).unwrap();
    for _ in 0..steps {
        gpu.step().unwrap();
        cpu.step().unwrap();
    }
    Some(largest_position_difference(
        &gpu.spheres().unwrap(),
        &cpu.spheres().unwrap(),
    ))
}

/// The largest distance between a sphere's positions in two engines.
fn largest_position_difference(
    a: &[(usize, talus::physics::sphere::Sphere)],
    b: &[(usize, talus::physics::sphere::Sphere)],
) -> f64 {
    assert_eq!(a.len(), b.len());
    a.iter()
        .zip(b)
        .map(|((i, x), (j, y))| {
            assert_eq!(i, j);
            (x.position_m - y.position_m).norm()
        })
        .fold(0.0, f64::max)
}

#[test]
fn one_step_of_the_cloud_matches_within_1e6_of_the_mean_radius() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::overlapping_cloud(dir.path());
    let Some(d) = max_position_difference(&s, 1, None) else {
        return;
    };
    eprintln!("one step: largest position difference {d:e} m");
    assert!(d <= 1e-6 * mean_radius(&s), "{d:e} m");
}

/// The first 200 steps of the pour, with the state read from buffers (as
/// on GPUs) and, where the device keeps them (lavapipe), from the state
/// texels. (A contact-rich system such as the overlapping cloud is
/// chaotic: after 200 steps f32 round-off has grown to about 5e-5 m there,
/// so such runs are compared by their statistics, as in
/// `packing_poly_settles_like_the_cpu_engine`.)
#[test]
fn two_hundred_steps_of_the_pour_match_within_1e4_of_the_mean_radius() {
    let s = common::load(&common::reference_scenario("packing-poly"));
    let Some(d) = max_position_difference(&s, 200, Some(false)) else {
        return;
    };
    eprintln!("200 steps of the pour, state in buffers: largest position difference {d:e} m");
    assert!(d <= 1e-4 * mean_radius(&s), "{d:e} m");
    if let Some(d) = max_position_difference(&s, 200, Some(true)) {
        eprintln!("200 steps of the pour, state texels: largest position difference {d:e} m");
        assert!(d <= 1e-4 * mean_radius(&s), "{d:e} m");
    }
}

/// Spheres that fall through an orifice and are removed below it (the tiny
/// orifice case of the reference-code tests, 500 steps): on the GPU, with
/// the state in buffers and in texels, the same two leave as on the CPU, the
/// others end where the CPU puts them, and a removed sphere carries no load
/// (the force pass gives it none, not even its weight).
#[test]
fn spheres_removed_below_an_orifice_leave_as_on_the_cpu_and_carry_no_load() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::load(&common::orifice_tiny(dir.path()));
    let mut cpu = CpuEngine::new(&s).unwrap();
    for _ in 0..s.run.steps {
        cpu.step().unwrap();
    }
    let expected = cpu.spheres().unwrap();
    assert_eq!(expected.len(), 18, "two of 20 fall through on the CPU");
    for texels in [false, true] {
        let Some(mut gpu) = common::gpu_engine_with_texels(&s, texels) else {
            continue;
        };
        for _ in 0..s.run.steps {
            gpu.step().unwrap();
        }
        let left = gpu.spheres().unwrap();
        // f32 round-off (offsets resolve about 1e-10 m here) grows through
        // the impacts on the plate (1.2e-7 m seen), so the bound is 1e-3 of the radius
        // (1.5 µm); a sphere that left on one engine only, or a wrong load
        // on it, is off by millimetres.
        let d = largest_position_difference(&left, &expected);
        eprintln!("orifice, texels {texels}: largest position difference {d:e} m");
        assert!(d <= 1e-3 * mean_radius(&s), "texels {texels}: {d:e} m");
        let forces = gpu.forces_n().unwrap();
        let removed: Vec<usize> = (0..forces.len())
            .filter(|id| left.iter().all(|(i, _)| i != id))
            .collect();
        assert_eq!(removed.len(), 2, "texels {texels}");
        for id in removed {
            assert_eq!(forces[id], Vec3::zeros(), "texels {texels}: sphere {id}");
        }
    }
}

/// A sphere that leaves while it touches another ends its history row, as
/// on the CPU: the force pass writes a row's end only where the contact
/// count changed, and a leaver's count (its contacts at its last step in
/// play) is what tells it to. Sphere 0 starts 10 µm above the removal
/// height, touching sphere 1, and leaves at the first step.
#[test]
fn a_sphere_that_leaves_in_contact_keeps_no_partner() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = common::orifice_tiny(dir.path());
    let (r, z) = (0.0015, -0.012 + 1e-5);
    std::fs::write(
        dir.path().join("spheres.csv"),
        format!(
            "id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s\n0,0.0,0.0,{z},{r},0.0,0.0,-2.0\n1,0.0,0.0,{},{r},0.0,0.0,-2.0\n",
            z + 2.0 * r - 1e-5
        ),
    )
    .unwrap();
    let s = common::load(&scenario);
    let mut cpu = CpuEngine::new(&s).unwrap();
    assert_eq!(cpu.contact_pairs(), vec![(0, 1)], "touching at the start");
    cpu.step().unwrap();
    assert_eq!(cpu.spheres().unwrap().len(), 1, "sphere 0 left on the CPU");
    let expected = cpu.history_by_id();
    assert!(expected.iter().all(|row| row.is_empty()), "{expected:?}");
    for texels in [false, true] {
        let Some(mut gpu) = common::gpu_engine_with_texels(&s, texels) else {
            continue;
        };
        assert_eq!(
            gpu.contact_pairs().unwrap(),
            vec![(0, 1)],
            "texels {texels}"
        );
        gpu.step().unwrap();
        assert_eq!(gpu.spheres().unwrap().len(), 1, "texels {texels}");
        let partners: Vec<Vec<u32>> = gpu
            .history_by_id()
            .unwrap()
            .iter()
            .map(|row| row.iter().map(|(p, _)| *p).collect())
            .collect();
        assert_eq!(partners, vec![Vec::<u32>::new(); 2], "texels {texels}");
    }
}

/// Walls of every kind, each pressed on by spheres at rest (the holed
/// plates also at the hole's rim), alone and all together: the initial
/// forces on the GPU match the CPU's within f32 round-off. The kernels are
/// compiled for the wall kinds a scenario has (WALL_KINDS, common.wgsl):
/// a kind compiled out by mistake leaves its spheres with their weight only.
#[test]
fn every_wall_kind_presses_on_spheres_as_on_the_cpu() {
    walls_press_as_on_the_cpu(0.0);
}

/// The same scene 10 m from the origin: a wall's distance is formed from
/// cell differences and offsets, as a pair's, not from absolute f32
/// coordinates (whose ulp there, 1 µm, is 0.2 % of these overlaps and
/// fails the 1e-4 bound).
#[test]
fn walls_ten_metres_from_the_origin_press_as_on_the_cpu() {
    walls_press_as_on_the_cpu(10.0);
}

fn walls_press_as_on_the_cpu(shift_m: f64) {
    let (x, z) = (|v: f64| v + shift_m, |v: f64| v + shift_m);
    let walls: [(&str, String); 5] = [
        (
            "floor",
            format!("kind = \"plane\"\npoint_m = [{}, {}, {}]\nnormal = [0.0, 0.0, 1.0]", x(0.0), x(0.0), z(-0.01)),
        ),
        (
            "rectangle",
            format!("kind = \"plane\"\npoint_m = [{}, {}, {}]\nnormal = [0.0, 0.0, 1.0]\nhole = {{ kind = \"rectangle\", size_x_m = 0.01, size_y_m = 0.01 }}", x(0.0), x(0.0), z(0.02)),
        ),
        (
            "circle",
            format!("kind = \"plane\"\npoint_m = [{}, {}, {}]\nnormal = [0.0, 0.0, 1.0]\nhole = {{ kind = \"circle\", radius_m = 0.006 }}", x(0.0), x(0.0), z(0.05)),
        ),
        (
            "cone",
            format!("kind = \"cone\"\ncenter_xy_m = [{}, {}]\nz_bottom_m = {}\nradius_bottom_m = 0.01\nz_top_m = {}\nradius_top_m = 0.03", x(0.0), x(0.0), z(0.07), z(0.09)),
        ),
        (
            "cylinder",
            format!("kind = \"cylinder\"\ncenter_xy_m = [{}, {}]\nradius_m = 0.04\nz_min_m = {}\nz_max_m = {}", x(0.0), x(0.0), z(0.0), z(0.1)),
        ),
    ];
    // Two spheres on each plate (on the solid part, and in the hole
    // against its rim), one on each other wall; r = 2 mm, none touching
    // another.
    let spheres: String = [
        (0.0, 0.02, -0.0085),
        (0.008, 0.0, 0.0215),
        (-0.0045, 0.0, 0.02),
        (0.0075, 0.0, 0.0515),
        (-0.0055, 0.0, 0.05),
        (0.0185, 0.0, 0.08),
        (0.0385, 0.0, 0.01),
    ]
    .iter()
    .map(|&(px, py, pz)| format!("{},{},{},0.002\n", x(px), x(py), z(pz)))
    .collect();
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("spheres.csv"),
        format!("x_m,y_m,z_m,r_m\n{spheres}"),
    )
    .unwrap();
    let subsets: Vec<Vec<usize>> = (0..walls.len())
        .map(|w| vec![w])
        .chain([(0..walls.len()).collect()])
        .collect();
    // All of them also behind 30 planes a metre away, which put the last
    // three past the first word of each sphere's near-wall bits (32 walls).
    let far_planes = (0..30)
        .map(|k| format!("[[walls]]\nname = \"far-{k}\"\n[walls.shape]\nkind = \"plane\"\npoint_m = [{}, {}, {}]\nnormal = [0.0, 0.0, 1.0]\n", x(0.0), x(0.0), z(-1.0)))
        .collect::<String>();
    let cases = subsets
        .into_iter()
        .map(|subset| (subset, String::new()))
        .chain([((0..walls.len()).collect(), far_planes)]);
    for (subset, before) in cases {
        let mut text = format!(
            "name = \"walls\"\ngravity_m_s2 = [0.0, 0.0, -9.81]\n[domain]\nmin_m = [{}, {}, {}]\nmax_m = [{}, {}, {}]\n[materials.standard]\ndensity_kg_m3 = 2500.0\nyoungs_modulus_pa = 5.0e6\npoisson_ratio = 0.3\nrestitution = 0.5\nfriction = 0.5\n[particles]\nmaterial = \"standard\"\nfile = \"spheres.csv\"\nmax_initial_overlap = 10.0\n",
            x(-0.05),
            x(-0.05),
            z(-0.02),
            x(0.05),
            x(0.05),
            z(0.11)
        );
        text += &before;
        for &w in &subset {
            let (name, shape) = &walls[w];
            text += &format!("[[walls]]\nname = \"{name}\"\n[walls.shape]\n{shape}\n");
        }
        text += "[run]\ndt_s = 2.0e-5\nduration_s = 2.0e-5\n[run.model]\nkind = \"hertz-mindlin\"\n[output]\nsample_interval_s = 2.0e-5\n";
        let path = dir.path().join("walls.toml");
        std::fs::write(&path, text).unwrap();
        let s = common::load(&path);
        let Some(mut gpu) = common::gpu_engine(&s) else {
            return;
        };
        let cpu = CpuEngine::new(&s).unwrap();
        let (gpu_forces, cpu_forces) = (gpu.forces_n().unwrap(), cpu.forces_n());
        let mut names: Vec<&str> = subset.iter().map(|&w| walls[w].0).collect();
        if !before.is_empty() {
            names.insert(0, "30 far planes");
        }
        let weight_n = sphere_mass_kg(0.002, 2500.0) * 9.81;
        let mut pressed = 0;
        for (i, (g, c)) in gpu_forces.iter().zip(&cpu_forces).enumerate() {
            let error = (g - c).norm();
            assert!(
                error <= 1e-4 * c.norm(),
                "shift {shift_m} m, walls {names:?}, sphere {i}: GPU {g:?}, CPU {c:?}, relative error {:.2e}",
                error / c.norm()
            );
            pressed += (c.norm() > 10.0 * weight_n) as usize;
        }
        // Each wall presses on its spheres (a plate on two).
        let expected: usize = subset
            .iter()
            .map(|&w| if w == 1 || w == 2 { 2 } else { 1 })
            .sum();
        assert_eq!(pressed, expected, "walls {names:?}");
    }
}

#[test]
fn impacts_match_hertz_on_the_gpu() {
    let elastic = common::load(&common::reference_scenario("collision-pair-elastic"));
    let Some(record) = common::run_gpu(&elastic) else {
        return;
    };
    common::impact::check_elastic_pair(&elastic, &record);
    common::impact::check_elastic_wall(&elastic, &record);
    let damped = common::load(&common::reference_scenario("collision-pair"));
    let record = common::run_gpu(&damped).unwrap();
    common::impact::check_damped(&damped, &record);
    common::impact::check_damped_contact_times(&damped, &record);
}

/// The relaxation model on the GPU, as its CPU test: the head-on approach
/// is absorbed, momentum is conserved, the overlaps are removed. f32 offsets
/// resolve ε × cell ≈ 5e-10 m, and velocities are position differences over
/// dt = 5e-7 s: a residual speed of a few such steps per dt (~1e-3 m/s)
/// survives the impact and moves a sphere for the rest of the run. So
/// velocities are checked to 8 steps per dt, overlaps to 4 steps, and
/// positions to 4 steps plus that residual speed over the run.
#[test]
fn relaxation_absorbs_the_approach_on_the_gpu() {
    let dir = tempfile::tempdir().unwrap();
    let path = common::variant(
        "collision-pair",
        dir.path(),
        &[(
            "kind = \"hertz-mindlin\"",
            "kind = \"relaxation\"\niterations = 8\nrelaxation_factor = 1.0",
        )],
    );
    // The sorted grid moves the previous positions with the spheres.
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        let s = with_grid(&common::load(&path), grid);
        let Some(record) = common::run_gpu(&s) else {
            return;
        };
        let resolution = f32::EPSILON as f64 * 2.0 * s.max_radius_m();
        let (overlap_tol, velocity_tol) = (4.0 * resolution, 8.0 * resolution / s.run.dt_s);
        let position_tol = overlap_tol + velocity_tol * s.duration_s();
        let v = |id| common::final_velocity(&record, id);
        assert!(
            (v(0) + v(1)).norm() < velocity_tol,
            "{} grid: momentum {:?}",
            grid.name(),
            v(0) + v(1)
        );
        for id in 0..3 {
            assert!(
                v(id).norm() < velocity_tol,
                "sphere {id} still moves: {:?}",
                v(id)
            );
        }
        let last = record.samples.last().unwrap();
        // δ = (δ/R*) R*, with R* at most the radius (2 mm, a wall contact).
        assert!(
            last.overlap_max_rel * 0.002 < overlap_tol,
            "overlap {}",
            last.overlap_max_rel
        );
        let x = |id: usize| record.final_state.spheres[id].1.position_m;
        assert!(
            ((x(0) - x(1)).norm() - 0.004).abs() < position_tol,
            "the pair is left touching: distance {:e}",
            (x(0) - x(1)).norm()
        );
        assert!(
            (x(2).z - 0.002).abs() < position_tol,
            "{} grid: the sphere rests on the floor",
            grid.name()
        );
    }
}

#[test]
fn energy_elastic_drift_in_f32_is_small() {
    let s = common::load(&common::reference_scenario("energy-elastic"));
    let Some(record) = common::run_gpu(&s) else {
        return;
    };
    let e0 = record.samples[0].total_energy_j();
    let drift = record
        .samples
        .iter()
        .map(|x| (x.total_energy_j() - e0).abs() / e0)
        .fold(0.0, f64::max);
    eprintln!("GPU energy drift at dt = 2e-5 s: {drift:.3e}");
    assert!(drift <= 5e-4, "drift {drift:e}");
}

#[test]
fn gpu_engine_without_an_adapter_says_how_to_get_one() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    // No DX12 adapter exists on Linux: the request finds nothing.
    let output = Command::new(common::talus_bin())
        .env("WGPU_BACKEND", "dx12")
        .args(["run", "--engine", "gpu", "--out"])
        .arg(&out)
        .arg(common::reference_scenario("collision-pair"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("lavapipe") && stderr.contains("--engine cpu"),
        "{stderr}"
    );
    assert!(!out.exists());
}

/// A GPU engine for `s` on a context whose binding and buffer limits are
/// lowered so that the per-sphere row tables (history, Verlet list) need
/// `chunks` buffers each, and read-backs go in rounds; the rows per chunk.
fn gpu_engine_in_chunks(
    s: &Scenario,
    chunks: u64,
) -> Option<(talus::Result<talus::engine::gpu::GpuEngine>, u64)> {
    let mut ctx = common::gpu()?;
    // The widest row: the history's, or the Verlet list's.
    let slots = s.run.max_contacts_per_particle;
    let (history_row, _) =
        talus::engine::gpu::buffers::bytes_per_sphere(slots, s.walls.len(), false);
    let list_row = 4 * talus::engine::gpu::buffers::neighbour_slots(slots) as u64;
    let row_bytes = history_row.max(list_row);
    let rows = (s.spheres.len() as u64)
        .div_ceil(chunks)
        .next_multiple_of(64);
    ctx.limits.max_storage_buffer_binding_size = row_bytes * rows;
    ctx.limits.max_buffer_size = row_bytes * rows;
    Some((talus::engine::gpu::GpuEngine::new(ctx, s), rows))
}

/// Past one binding (4 GiB on common drivers, 128 MiB on lavapipe) the
/// history and the Verlet list are split across buffers, each kernel that
/// touches them running once per chunk: on the overlapping cloud the split
/// engine's forces match the CPU's within f32 round-off and one step its
/// contacts and positions (as the unsplit engine's do, in the tests above),
/// and a checkpoint holds each table whole, so it restores into an engine
/// split otherwise. (GPU runs are not bit-reproducible, the linked-list
/// grid's order comes from atomics, so runs are compared with the CPU.)
#[test]
fn row_tables_split_across_buffers_give_the_same_physics() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::overlapping_cloud(dir.path());
    assert!(s.run.neighbour_skin_m > 0.0 && s.run.grid == GridKind::LinkedList);
    let Some((split, _)) = gpu_engine_in_chunks(&s, 3) else {
        return;
    };
    let mut split = split.unwrap();
    assert_eq!(split.row_chunks(), 3);
    let mut cpu = CpuEngine::new(&s).unwrap();
    let gpu_forces = split.forces_n().unwrap();
    let cpu_forces = cpu.forces_n();
    for (i, bound) in force_bounds(&s).into_iter().enumerate() {
        let error = (gpu_forces[i] - cpu_forces[i]).norm();
        assert!(
            error <= bound,
            "sphere {i}: error {error:e} > bound {bound:e}"
        );
    }
    split.step().unwrap();
    cpu.step().unwrap();
    assert!(split.neighbour_builds().unwrap() >= 1);
    let pairs = split.contact_pairs().unwrap();
    assert!(pairs.len() > 2000, "{} contacts", pairs.len());
    assert_eq!(pairs, cpu.contact_pairs());
    let g = split.spheres().unwrap();
    let d = largest_position_difference(&g, &cpu.spheres().unwrap());
    assert!(d <= 1e-6 * mean_radius(&s), "{d:e} m");
    // Split into 3 saved, restored into 1 and into 2: the same state.
    let state = split.save_state().unwrap();
    let expected = (split.history_by_id().unwrap(), g);
    let mut whole = common::gpu_engine(&s).unwrap();
    let mut halves = gpu_engine_in_chunks(&s, 2).unwrap().0.unwrap();
    for restored in [&mut whole, &mut halves] {
        restored.restore_state(&state).unwrap();
        let got = (
            restored.history_by_id().unwrap(),
            restored.spheres().unwrap(),
        );
        assert!(got == expected, "{} chunks", restored.row_chunks());
    }
    assert_eq!((whole.row_chunks(), halves.row_chunks()), (1, 2));
}

/// The sorted grid moves history rows between any two slots at every
/// build, so it keeps them in one buffer and refuses more spheres than
/// that holds, saying how many fit.
#[test]
fn a_scenario_too_large_for_the_device_says_how_many_spheres_fit() {
    let dir = tempfile::tempdir().unwrap();
    let s = with_grid(&common::bed_forming(dir.path()), GridKind::Sorted);
    let Some((engine, rows)) = gpu_engine_in_chunks(&s, 3) else {
        return;
    };
    let Err(err) = engine else {
        panic!("a history larger than one binding was accepted on the sorted grid");
    };
    let message = err.to_string();
    assert!(message.contains("sorted grid"), "{message}");
    assert!(
        message.contains(&format!("at most {rows} spheres fit")),
        "{message}"
    );
}

#[test]
fn contact_slot_overflow_stops_the_run_with_the_number_needed() {
    let dir = tempfile::tempdir().unwrap();
    let cloud = common::overlapping_cloud(dir.path());
    let mut s = cloud.clone();
    s.run.max_contacts_per_particle = 2;
    let Err(needed) = CpuEngine::new(&s) else {
        panic!("the CPU engine accepted too few slots");
    };
    let needed = needed.to_string();
    assert!(
        needed.contains("raise run.max_contacts_per_particle to at least"),
        "{needed}"
    );
    let Some(mut gpu) = common::gpu_engine(&s) else {
        return;
    };
    let err = gpu
        .sample()
        .expect_err("the GPU engine reports it at the first sample")
        .to_string();
    assert!(err.contains("more than the 2 history slots"), "{err}");
    // Both engines name the same requirement: the most contacts of any sphere.
    let most = |m: &str| {
        m.rsplit("at least ")
            .next()
            .unwrap()
            .trim_end_matches(')')
            .to_string()
    };
    assert_eq!(most(&err), most(&needed));
}

/// A device that does not finish its work in time (here: a timeout shorter
/// than any step) is an error with a fix, not a hang.
#[test]
fn a_gpu_that_does_not_finish_in_time_is_an_error_not_a_hang() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let o = std::process::Command::new(common::talus_bin())
        .args(["run", "--engine", "gpu", "--out"])
        .arg(dir.path().join("out"))
        .arg(common::reference_scenario("packing-small"))
        .env(talus::engine::gpu::context::TIMEOUT_VARIABLE, "0.000001")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("did not finish its work within"),
        "{stderr}"
    );
    assert!(stderr.contains("fix:"), "{stderr}");
    assert!(!dir.path().join("out/series.csv").exists());
}

/// The GPU's Verlet list misses no contact: after 0.3 s of the pour (the
/// bed forming, hundreds of list builds), the contacts the engine recorded
/// at its last force evaluation are exactly the overlapping pairs of its
/// own positions, found by brute force in f64 — except pairs within f32
/// round-off of touching. A stale list would leave overlaps unrecorded.
#[test]
fn the_gpu_verlet_list_misses_no_contact_while_a_bed_forms() {
    let dir = tempfile::tempdir().unwrap();
    let s = common::bed_forming(dir.path());
    assert!(s.run.neighbour_skin_m > 0.0);
    let Some(mut gpu) = common::gpu_engine(&s) else {
        return;
    };
    for _ in 0..s.run.steps {
        gpu.step().unwrap();
    }
    let builds = gpu.neighbour_builds().unwrap();
    assert!(builds > 10, "{builds} list builds");
    let recorded: BTreeSet<(usize, usize)> = gpu.contact_pairs().unwrap().into_iter().collect();
    let spheres = gpu.spheres().unwrap();
    let (geometric, borderline) = common::overlapping_pairs(&spheres, 1e-7 * mean_radius(&s));
    let (geometric, borderline): (BTreeSet<_>, BTreeSet<_>) = (
        geometric.into_iter().collect(),
        borderline.into_iter().collect(),
    );
    assert!(
        geometric.len() > 1000,
        "a bed: {} contacts",
        geometric.len()
    );
    let missed: Vec<_> = geometric.difference(&recorded).collect();
    let extra: Vec<_> = recorded
        .difference(&geometric)
        .filter(|p| !borderline.contains(p))
        .collect();
    eprintln!(
        "{builds} list builds, {} contacts, {} borderline",
        geometric.len(),
        borderline.len()
    );
    assert!(
        missed.is_empty(),
        "overlaps the GPU did not record: {missed:?}"
    );
    assert!(
        extra.is_empty(),
        "recorded pairs that do not overlap: {extra:?}"
    );
    // Wall contacts too: the force pass tests only the walls each build
    // noted near a sphere. Its count lies between the overlaps deeper than
    // the tolerance and those within it.
    let wall_contacts = gpu.sample().unwrap().n_wall_contacts as usize;
    let tolerance = 1e-7 * mean_radius(&s);
    let overlapping = |extra_reach: f64| {
        let walls = s.walls.iter().filter(|w| w.enabled);
        walls
            .map(|w| {
                spheres
                    .iter()
                    .filter(|(_, b)| {
                        let reach = b.radius_m + extra_reach;
                        w.geometry.proximity(&b.position_m, reach).is_some()
                    })
                    .count()
            })
            .sum::<usize>()
    };
    let (certain, possible) = (overlapping(-tolerance), overlapping(tolerance));
    assert!(certain > 100, "a bed on the floor: {certain} wall contacts");
    assert!(
        (certain..=possible).contains(&wall_contacts),
        "{wall_contacts} wall contacts recorded, {certain} to {possible} overlaps"
    );
}

/// A GPU sample describes the state at its own time, not one sample
/// earlier: each row of the head-on impact's series (sampled every step)
/// matches the CPU's row of the same time to f32 round-off (measured: 1.2e-4
/// of the initial energy at worst). Before the fix the reduce ran ahead of
/// the steps it was to follow, and every row held the previous sample's
/// energies (2.7e-3 apart at the impact).
#[test]
fn samples_hold_the_state_of_their_own_time() {
    let s = common::load(&common::reference_scenario("collision-pair"));
    let Some(gpu) = common::run_gpu(&s) else {
        return;
    };
    let cpu = common::run_cpu(&s);
    assert_eq!(gpu.samples.len(), cpu.samples.len());
    let scale = cpu.samples[0].ke_trans_j;
    let worst = gpu
        .samples
        .iter()
        .zip(&cpu.samples)
        .map(|(g, c)| {
            assert_eq!(g.t_s, c.t_s);
            (g.ke_trans_j - c.ke_trans_j).abs() / scale
        })
        .fold(0.0, f64::max);
    assert!(
        worst < 1e-3,
        "kinetic energies differ by {worst:e} of the initial energy"
    );
    // Closer to the CPU row of its own time than to the one a sample
    // before, summed over the series: what a one-sample lag reverses.
    let distance = |cpu_rows: &[talus::record::Sample]| -> f64 {
        gpu.samples[1..]
            .iter()
            .zip(cpu_rows)
            .map(|(g, c)| (g.ke_trans_j - c.ke_trans_j).abs())
            .sum()
    };
    let (aligned, lagged) = (distance(&cpu.samples[1..]), distance(&cpu.samples));
    assert!(
        aligned < 0.5 * lagged,
        "rows are {aligned:e} from their own time, {lagged:e} from the sample before"
    );
}

/// `GpuEngine::profile` (what `talus bench` reports) takes real steps: 50
/// ordinary and 150 profiled steps of the pour match the CPU after 200 as
/// the 200-step test does, and the clock says 200 steps. Every stage takes
/// device time, and all of them no more than the call's wall time.
#[test]
fn profiled_steps_are_steps_and_every_stage_takes_device_time() {
    let s = common::load(&common::reference_scenario("packing-poly"));
    let Some(mut gpu) = common::gpu_engine(&s) else {
        return;
    };
    let mut cpu = CpuEngine::new(&s).unwrap();
    for _ in 0..200 {
        cpu.step().unwrap();
    }
    for _ in 0..50 {
        gpu.step().unwrap();
    }
    let started = std::time::Instant::now();
    let profile = gpu.profile(150).unwrap();
    let wall_s = started.elapsed().as_secs_f64();
    let profile = profile.expect("lavapipe and the GPUs talus targets write timestamps");
    assert_eq!(profile.steps, 150);
    let names: Vec<&str> = profile.stages.iter().map(|(n, _)| *n).collect();
    assert_eq!(names, ["kick and drift", "grid and list", "forces"]);
    for (name, seconds) in &profile.stages {
        assert!(
            seconds.is_finite() && *seconds > 0.0,
            "{name}: {seconds} s per step"
        );
    }
    let device_s: f64 = profile.stages.iter().map(|(_, s)| s * 150.0).sum();
    assert!(
        device_s <= wall_s,
        "{device_s} s of device time in {wall_s} s"
    );
    assert_eq!(gpu.sample().unwrap().t_s, cpu.sample().unwrap().t_s);
    let d = largest_position_difference(&gpu.spheres().unwrap(), &cpu.spheres().unwrap());
    assert!(d <= 1e-4 * mean_radius(&s), "{d:e} m after 200 steps");
}

/// The memory check's bytes per sphere are what the engine allocates: two
/// engines on the same domain and grid cells, one with a third of the
/// spheres, differ by exactly that many bytes per sphere, on either grid
/// (the cells and the fixed buffers cancel).
#[test]
fn device_buffers_grow_by_the_estimated_bytes_per_sphere() {
    let mut s = common::load(&common::reference_scenario("packing-small"));
    // Largest first, so the smaller set keeps the largest radius (the cell).
    s.spheres
        .sort_by(|a, b| b.radius_m.partial_cmp(&a.radius_m).unwrap());
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        let full = with_grid(&s, grid);
        let mut part = full.clone();
        part.spheres.truncate(full.spheres.len() / 3);
        let Some(big) = common::gpu_engine(&full) else {
            return;
        };
        let small = common::gpu_engine(&part).unwrap();
        let added = (full.spheres.len() - part.spheres.len()) as u64;
        let per_sphere =
            talus::engine::gpu::GpuEngine::bytes_per_sphere(&full, big.keeps_state_texels());
        assert_eq!(
            big.device_bytes() - small.device_bytes(),
            per_sphere * added,
            "{grid:?}: {per_sphere} B per sphere estimated"
        );
    }
}

/// On a device that keeps state texels (buffers.rs StateTexels: lavapipe)
/// the kernels read the state from them: every writer of the mirrored
/// buffers keeps the texels equal (the loads' buffers are filled from
/// their texels when read), on both grids (the sorted one reorders the
/// spheres at every step) and after a checkpoint is restored into an
/// engine whose texels hold the scenario's start.
#[test]
fn state_texels_follow_the_sphere_state() {
    // Thousands of contacts from the first step: the loads are not only
    // the weights.
    let dir = tempfile::tempdir().unwrap();
    let s = common::overlapping_cloud(dir.path());
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        let s = with_grid(&s, grid);
        let Some(mut engine) = common::gpu_engine_with_texels(&s, true) else {
            eprintln!("skipped: the device keeps no state texels");
            return;
        };
        assert!(engine.keeps_state_texels());
        let agree = |found, when: &str| texels_agree(found, &format!("{grid:?} {when}"));
        agree(engine.texel_mismatches().unwrap(), "at the start");
        for _ in 0..50 {
            engine.step().unwrap();
        }
        assert!(engine.contact_pairs().unwrap().len() > 1000);
        agree(engine.texel_mismatches().unwrap(), "after 50 steps");
        let state = engine.save_state().unwrap();
        let mut restored = common::gpu_engine_with_texels(&s, true).unwrap();
        restored.restore_state(&state).unwrap();
        agree(restored.texel_mismatches().unwrap(), "restored");
    }
    // More spheres than a texture row holds (8192): whole rows and a
    // partial one, copied and written.
    let path = talus::bench::scaled_packing(
        9000,
        talus::bench::Psd::Narrow,
        GridKind::LinkedList,
        10,
        None,
        dir.path(),
    )
    .unwrap();
    let mut engine = common::gpu_engine_with_texels(&common::load(&path), true).unwrap();
    // At the start the velocities' texels hold only what the host copied.
    texels_agree(engine.texel_mismatches().unwrap(), "9000 spheres");
    for _ in 0..5 {
        engine.step().unwrap();
    }
    texels_agree(engine.texel_mismatches().unwrap(), "9000 spheres, 5 steps");
}

/// Every mirrored array (seven: StateTexels::mirrored) equals its buffer.
fn texels_agree(found: Vec<(&str, usize)>, when: &str) {
    assert!(found.len() >= 6, "{when}: {found:?}");
    let differing: Vec<_> = found.into_iter().filter(|(_, k)| *k > 0).collect();
    assert!(differing.is_empty(), "{when}: {differing:?}");
}

/// Where a real GPU is expected (scripts/gpu-bench), lavapipe must not
/// stand in for it unnoticed: `TALUS_REQUIRE_GPU=discrete` refuses any
/// adapter that is not a discrete GPU, naming the one found; a discrete
/// GPU runs.
#[test]
fn a_discrete_gpu_requirement_refuses_a_cpu_adapter_and_names_it() {
    let Some(ctx) = common::gpu() else {
        return;
    };
    let discrete = ctx.adapter.device_type == wgpu::DeviceType::DiscreteGpu;
    let dir = tempfile::tempdir().unwrap();
    let out = std::process::Command::new(common::talus_bin())
        .env("TALUS_REQUIRE_GPU", "discrete")
        .args(["run", "--engine", "gpu", "--out"])
        .arg(dir.path().join("out"))
        .arg(common::reference_scenario("collision-pair"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if discrete {
        assert!(out.status.success(), "{stderr}");
    } else {
        assert_eq!(out.status.code(), Some(2), "{stderr}");
        assert!(
            stderr.contains("TALUS_REQUIRE_GPU=discrete") && stderr.contains(&ctx.adapter.name),
            "{stderr}"
        );
        assert!(
            !dir.path().join("out").exists(),
            "a refused run made its folder"
        );
    }
}

/// The paths that real limits first take at millions of spheres, taken at
/// N = 2000 by lowering the limits: every kernel as a 2D dispatch (3
/// workgroups per dimension) and the per-sphere row tables split into
/// chunks of 128 spheres (a 64 KiB binding limit, 464 B per row). 100 steps of the
/// overlapping cloud, every sphere in contact, end where the defaults do,
/// within f32 round-off of a different summation order.
#[test]
fn lowered_dispatch_and_binding_limits_give_the_default_results() {
    if common::gpu().is_none() {
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    common::overlapping_cloud(dir.path());
    let run = |name: &str, env: &[(&str, &str)]| -> Vec<Vec<f64>> {
        let out = dir.path().join(name);
        let mut command = std::process::Command::new(common::talus_bin());
        for (k, v) in env {
            command.env(k, v);
        }
        let o = command
            .args(["run", "--engine", "gpu", "--out"])
            .arg(&out)
            .arg(dir.path().join("scenario.toml"))
            .output()
            .unwrap();
        assert!(
            o.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        std::fs::read_to_string(out.join("final.csv"))
            .unwrap()
            .lines()
            .skip(1)
            .map(|l| l.split(',').map(|v| v.parse().unwrap()).collect())
            .collect()
    };
    let defaults = run("defaults", &[]);
    let lowered = run(
        "lowered",
        &[
            ("TALUS_GPU_GROUPS_PER_DIMENSION", "3"),
            ("TALUS_GPU_BINDING_LIMIT_BYTES", "65536"),
        ],
    );
    assert_eq!(defaults.len(), lowered.len());
    let mut worst = [0.0f64; 2];
    for (a, b) in defaults.iter().zip(&lowered) {
        assert_eq!(a[0], b[0], "ids");
        for c in 1..4 {
            worst[0] = worst[0].max((a[c] - b[c]).abs());
        }
        for c in 5..8 {
            worst[1] = worst[1].max((a[c] - b[c]).abs());
        }
    }
    eprintln!(
        "largest differences: position {:.3e} m, velocity {:.3e} m/s",
        worst[0], worst[1]
    );
    // f32 positions of a 60 mm cloud carry ~4e-9 m; 100 steps of contacts
    // with another summation order stay far below a micrometre.
    assert!(worst[0] < 1e-6 && worst[1] < 1e-3, "{worst:?}");
}

/// A dense bed for 2000 steps (0.04 s) on the GPU against the CPU, on both
/// grids, with the state in texels and in buffers, and the CPU's sorted
/// grid against its linked lists: packing-small's settled
/// bed (LIGGGHTS' realization 0 final state, 1000 spheres in some 2200
/// contacts) under gravity, still creeping. The bound is derived, not
/// fitted: the CPU run again from a start nudged by 3e-8 m per sphere in
/// random directions (100 f32 ulps of a position offset, ε·cell ≈ 3e-10
/// m). The GPU's positions (root mean square), forces and springs (the
/// largest differences) must differ from the CPU's by less than that run's
/// do, with the same contacts sphere by sphere. Measured on lavapipe, the
/// GPU against a 1e-8 m nudge: positions 1.3e-8 m against 1.5e-8, forces
/// 1.8e-6 N against 6.6e-6, springs 1.2e-8 m against 4.2e-7: the GPU's f32
/// keeps the bed about as a 1e-8 m error of the start would. A spring
/// reset or mis-scaled, a missed contact or a wrong force differ by the
/// spring itself (1e-5 m) or a weight (8e-4 N).
#[test]
fn a_dense_bed_holds_as_on_the_cpu_over_two_thousand_steps() {
    const STEPS: usize = 2000;
    type Row = Vec<(u32, Vec3)>;
    struct State {
        positions: Vec<Vec3>,
        forces: Vec<Vec3>,
        springs: Vec<Row>,
    }
    /// The root mean square difference of positions (m), the largest of
    /// forces (N) and springs (m). (A position's largest difference is one
    /// sphere slipping at a different step in either run.)
    fn difference(a: &State, b: &State) -> [f64; 3] {
        let most = |v: &mut dyn Iterator<Item = f64>| v.fold(0.0, f64::max);
        let squares: f64 = a
            .positions
            .iter()
            .zip(&b.positions)
            .map(|(x, y)| (x - y).norm_squared())
            .sum();
        [
            (squares / a.positions.len() as f64).sqrt(),
            most(&mut a.forces.iter().zip(&b.forces).map(|(x, y)| (x - y).norm())),
            most(
                &mut a
                    .springs
                    .iter()
                    .zip(&b.springs)
                    .flat_map(|(x, y)| x.iter().zip(y).map(|((_, p), (_, q))| (p - q).norm())),
            ),
        ]
    }
    let dir = tempfile::tempdir().unwrap();
    let mut s = common::settled_bed(dir.path(), "duration_s = 0.04");
    let run_cpu = |s: &Scenario| -> State {
        let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
        pool.install(|| {
            let mut cpu = CpuEngine::new(s).unwrap();
            for _ in 0..STEPS {
                cpu.step().unwrap();
            }
            let positions = cpu
                .spheres()
                .unwrap()
                .iter()
                .map(|(_, b)| b.position_m)
                .collect();
            State {
                positions,
                forces: cpu.forces_n(),
                springs: cpu.history_by_id(),
            }
        })
    };
    let cpu = run_cpu(&s);
    let contacts: usize = cpu.springs.iter().map(Vec::len).sum();
    assert!(contacts > 4000, "a dense bed: {contacts} contact ends");
    let mut nudged = s.clone();
    let mut rng = SeededRng::new(7);
    for b in &mut nudged.spheres {
        let mut d = || rng.uniform_in(-1.0, 1.0);
        b.position_m += Vec3::new(d(), d(), d()).normalize() * 3e-8;
    }
    let bound = difference(&run_cpu(&nudged), &cpu);
    eprintln!("CPU from a start nudged by 3e-8 m: {bound:?} (positions m, forces N, springs m)");
    // The CPU's sorted grid against its linked lists: the same contacts
    // summed in another order (issue 24 item 6).
    let mut sorted = s.clone();
    sorted.run.grid = GridKind::Sorted;
    let cpu_sorted = run_cpu(&sorted);
    let found = difference(&cpu_sorted, &cpu);
    eprintln!("CPU sorted grid against linked lists: {found:?}");
    for (i, (a, b)) in cpu_sorted.springs.iter().zip(&cpu.springs).enumerate() {
        let partners = |row: &Row| row.iter().map(|(p, _)| *p).collect::<Vec<_>>();
        assert_eq!(
            partners(a),
            partners(b),
            "CPU sorted grid: sphere {i}'s contacts"
        );
    }
    // In f64 (ε = 1.1e-16): measured 3e-17 m, 8e-15 N, 4e-17 m; a nudge of
    // 1e-12 m would move the bed by some 1e-12 m (linear below 3e-8).
    let f64_bound = [1e-12, 1e-9, 1e-12];
    for k in 0..3 {
        assert!(
            found[k] < f64_bound[k],
            "CPU sorted grid: {found:?} against {f64_bound:?}"
        );
    }
    let mut compared = 0;
    for grid in [GridKind::LinkedList, GridKind::Sorted] {
        s.run.grid = grid;
        for texels in [false, true] {
            let Some(mut gpu) = common::gpu_engine_with_texels(&s, texels) else {
                continue;
            };
            let what = format!("{} grid, texels {texels}", grid.name());
            for _ in 0..STEPS {
                gpu.step().unwrap();
            }
            let ids: Vec<usize> = gpu.spheres().unwrap().iter().map(|(i, _)| *i).collect();
            assert_eq!(
                ids,
                (0..s.spheres.len()).collect::<Vec<_>>(),
                "{what}: every sphere kept"
            );
            let state = State {
                positions: gpu
                    .spheres()
                    .unwrap()
                    .iter()
                    .map(|(_, b)| b.position_m)
                    .collect(),
                forces: gpu.forces_n().unwrap(),
                springs: gpu.history_by_id().unwrap(),
            };
            for (i, (g, c)) in state.springs.iter().zip(&cpu.springs).enumerate() {
                let partners = |row: &Row| row.iter().map(|(p, _)| *p).collect::<Vec<_>>();
                assert_eq!(partners(g), partners(c), "{what}: sphere {i}'s contacts");
            }
            let found = difference(&state, &cpu);
            eprintln!("{what}: GPU against CPU {found:?}");
            for (k, name) in ["positions", "forces", "springs"].iter().enumerate() {
                assert!(
                    found[k] < bound[k],
                    "{what}: {name} differ by {:.2e}, a 3e-8 m nudge by {:.2e}",
                    found[k],
                    bound[k]
                );
            }
            compared += 1;
        }
    }
    assert!(compared >= 2, "both grids ran");
}

/// The WGSL contact law where a pair only just touches: found touching by
/// dot(Δ, Δ) < (ri + rj)², a pair's overlap radius_sum − sqrt(dot) comes
/// out slightly negative where sqrt is not exactly rounded (Vulkan allows a
/// few ulp; NVIDIA's fast path and Metal's fast math use them), and the
/// Hertz law's sqrt(R* δ) was then a NaN force stored in the history.
/// Lavapipe's sqrt is exact, so the kernel is handed such overlaps
/// directly: from one ulp of a 4 mm radius sum (2.3e-10 m) to 1e-7 m, the
/// force, torque, spring and energy are finite, and there is no force (a
/// contact without overlap carries none). Fails without common.wgsl's
/// max(overlap, 0).
#[test]
fn the_wgsl_contact_law_is_finite_at_a_slightly_negative_overlap() {
    use talus::engine::gpu::bindings::BindingTable;
    use talus::engine::gpu::kernel::KernelFamily;
    let Some(ctx) = common::gpu() else {
        return;
    };
    const OVERLAPS: [f32; 4] = [-2.3e-10, -1e-9, -1e-8, -1e-7];
    let source = format!(
        r#"
const OVERLAPS = array<f32, 4>({}, {}, {}, {});
@compute @workgroup_size(1)
fn grazing() {{
    // E*, G*, beta (e = 0.5), friction, √(4G*/E*); R* = 1 mm, m* = 4e-5 kg.
    let pair = Pair(2.747e6, 1.0e6, -0.2155, 0.5, 1.2067);
    for (var k = 0u; k < 4u; k++) {{
        let c = kinematics(vec3<f32>(0.0, 0.0, 1.0), OVERLAPS[k], vec3<f32>(0.01, 0.0, -0.1),
                           vec3<f32>(0.0), 2.0e-3, 1.0e-3, 4.0e-5);
        let r = respond(LAW_HERTZ_MINDLIN, pair, c, vec3<f32>(1.0e-7, 0.0, 0.0), 2.0e-5, true, 0.0);
        out[3u * k] = vec4<f32>(r.force, r.elastic_energy);
        out[3u * k + 1u] = vec4<f32>(r.torque, 0.0);
        out[3u * k + 2u] = vec4<f32>(r.shear, 0.0);
    }}
}}
"#,
        OVERLAPS[0], OVERLAPS[1], OVERLAPS[2], OVERLAPS[3]
    );
    let out = storage(&ctx, "grazing out", &[0f32; 48]);
    let table = BindingTable::new().read_write("out", "array<vec4<f32>>", &out);
    let family = KernelFamily::new(&ctx.device, "grazing", &source, &table)
        .unwrap_or_else(|e| panic!("{e}"));
    let pipeline = family.pipeline(&ctx.device, "grazing", &[]).unwrap();
    let group = family.bind(&ctx.device, &table);
    let mut encoder = ctx.device.create_command_encoder(&Default::default());
    {
        let mut pass = encoder.begin_compute_pass(&Default::default());
        pass.set_pipeline(&pipeline);
        pass.set_bind_group(0, &group, &[]);
        pass.dispatch_workgroups(1, 1, 1);
    }
    ctx.queue.submit([encoder.finish()]);
    let bytes = ctx.read(&[(&out, 48 * 4)]).unwrap();
    let values: &[f32] = bytemuck::cast_slice(&bytes[0]);
    for (k, overlap) in OVERLAPS.iter().enumerate() {
        let row = &values[12 * k..12 * k + 12];
        assert!(
            row.iter().all(|v| v.is_finite()),
            "overlap {overlap:e}: force, energy, torque, spring {row:?}"
        );
        assert!(
            row[..4].iter().all(|&v| v == 0.0),
            "overlap {overlap:e}: no overlap, no force: {:?}",
            &row[..4]
        );
    }
}
