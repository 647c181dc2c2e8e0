//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod impact;

use std::path::{Path, PathBuf};

use talus::engine::cpu::CpuEngine;
use talus::engine::driver;
use talus::record::RunRecord;
use talus::scenario::distribution::SeededRng;
use talus::scenario::{LoadOptions, Scenario};

/// The repository the tests read their scenarios from: `TALUS_REPO` where
/// the test binary runs away from its build (a packed folder on a GPU
/// machine, scripts/gpu-pack), else the one it was built in.
pub fn repo() -> &'static Path {
    static REPO: std::sync::OnceLock<PathBuf> = std::sync::OnceLock::new();
    REPO.get_or_init(|| match std::env::var_os("TALUS_REPO") {
        Some(dir) => PathBuf::from(dir),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")),
    })
}

/// The talus binary the command-line tests run: `TALUS_BIN` in a packed
/// folder, else the one cargo built beside the tests.
pub fn talus_bin() -> PathBuf {
    match std::env::var_os("TALUS_BIN") {
        Some(bin) => PathBuf::from(bin),
        None => PathBuf::from(env!("CARGO_BIN_EXE_talus")),
    }
}

/// `talus ARGS` run in `dir`, with no TALUS_REFERENCES of the caller's.
pub fn talus_in(dir: &Path, args: &[&str]) -> std::process::Output {
    std::process::Command::new(talus_bin())
        .args(args)
        .current_dir(dir)
        .env_remove("TALUS_REFERENCES")
        .output()
        .unwrap()
}

/// A command's stdout and stderr, for assertion messages and searches.
pub fn output_text(o: &std::process::Output) -> String {
    format!(
        "{}\n{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

pub fn reference_scenario(case: &str) -> PathBuf {
    repo().join("reference").join(case).join("scenario.toml")
}

pub fn load(path: &Path) -> Scenario {
    Scenario::load(path, LoadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// The `[materials.standard]` table of the small test scenes: glass-like
/// spheres softened to E = 5 MPa, with the restitution and friction given.
pub fn standard_material(restitution: f64, friction: f64) -> String {
    format!(
        "[materials.standard]\ndensity_kg_m3 = 2500.0\nyoungs_modulus_pa = 5.0e6\npoisson_ratio = 0.3\nrestitution = {restitution:?}\nfriction = {friction:?}\n"
    )
}

/// Runs on the CPU engine inside a worker pool, as `talus run` does: called
/// from outside a pool, every parallel loop would be handed over to the pool
/// and waited for, which dominates the cost of a step for a few spheres.
pub fn run_cpu(scenario: &Scenario) -> RunRecord {
    let pool = rayon::ThreadPoolBuilder::new().build().unwrap();
    pool.install(|| {
        let mut engine = CpuEngine::new(scenario).unwrap_or_else(|e| panic!("{e}"));
        driver::run(scenario, &mut engine, |_| {}).unwrap_or_else(|e| panic!("{e}"))
    })
}

/// A copy of a reference scenario with some of its text replaced, written
/// into `dir` (with the reference folder's other files, e.g. sphere CSVs).
pub fn variant(case: &str, dir: &Path, replacements: &[(&str, &str)]) -> PathBuf {
    let source = reference_scenario(case);
    let mut text = std::fs::read_to_string(&source).unwrap();
    for (from, to) in replacements {
        assert!(text.contains(from), "{case}: `{from}` not in the scenario");
        text = text.replace(from, to);
    }
    for entry in std::fs::read_dir(source.parent().unwrap()).unwrap() {
        let entry = entry.unwrap();
        if entry.file_type().unwrap().is_file() {
            std::fs::copy(entry.path(), dir.join(entry.file_name())).unwrap();
        }
    }
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).unwrap();
    path
}

/// Velocity of sphere `id` at the end of a run.
pub fn final_velocity(record: &RunRecord, id: usize) -> talus::physics::Vec3 {
    let (_, sphere) = record
        .final_state
        .spheres
        .iter()
        .find(|(i, _)| *i == id)
        .unwrap();
    sphere.velocity_m_s
}

/// A scenario of 2000 spheres at random (overlapping) positions: solid
/// fraction about 0.3, so most spheres touch several others.
pub fn overlapping_cloud(dir: &Path) -> Scenario {
    let mut rng = SeededRng::new(99);
    let mut csv = String::from("x_m,y_m,z_m,r_m\n");
    for _ in 0..2000 {
        let (x, y, z) = (
            rng.uniform_in(-0.03, 0.03),
            rng.uniform_in(-0.03, 0.03),
            rng.uniform_in(0.0, 0.064),
        );
        csv += &format!("{x},{y},{z},{}\n", rng.uniform_in(0.0016, 0.0024));
    }
    std::fs::write(dir.join("cloud.csv"), csv).unwrap();
    let path = variant(
        "packing-poly",
        dir,
        &[
            ("count = 2000\nseed = 1\ndistribution = { kind = \"uniform\", min_m = 0.0016, max_m = 0.0024 }\n[particles.insertion]\nregion_min_m = [-0.02, -0.02, 0.01]\nregion_max_m = [0.02, 0.02, 0.16]\n", "file = \"cloud.csv\"\n# Random centres: deep overlaps on purpose, for the grids.\nmax_initial_overlap = 10.0\n"),
            ("min_m = [-0.021, -0.021, -0.001]\nmax_m = [0.021, 0.021, 0.17]", "min_m = [-0.04, -0.04, -0.01]\nmax_m = [0.04, 0.04, 0.1]"),
            ("min_m = [-0.02, -0.02, 0.0]\nmax_m = [0.02, 0.02, 0.17]", "min_m = [-0.03, -0.03, 0.0]\nmax_m = [0.03, 0.03, 0.1]"),
            ("duration_s = 1.0", "duration_s = 0.002\nmax_overlap_per_radius = 100.0"),
            ("snapshot_times_s = [0.5]", "snapshot_times_s = []"),
            ("sample_interval_s = 0.01", "sample_interval_s = 0.001"),
        ],
    );
    load(&path)
}

/// A GPU device, or `None` (the test then skips) when there is none; with
/// TALUS_REQUIRE_GPU=1 (as scripts/test sets) a missing adapter fails.
pub fn gpu() -> Option<talus::engine::gpu::context::GpuContext> {
    match talus::engine::gpu::context::GpuContext::new() {
        Ok(ctx) => Some(ctx),
        Err(e) if std::env::var("TALUS_REQUIRE_GPU").is_ok_and(|v| v == "1" || v == "discrete") => {
            panic!("TALUS_REQUIRE_GPU is set, but {e}")
        }
        Err(e) => {
            eprintln!("GPU test skipped: {e}");
            None
        }
    }
}

pub fn gpu_engine(scenario: &Scenario) -> Option<talus::engine::gpu::GpuEngine> {
    let ctx = gpu()?;
    Some(talus::engine::gpu::GpuEngine::new(ctx, scenario).unwrap_or_else(|e| panic!("{e}")))
}

/// A GPU engine with its state texels (buffers.rs StateTexels) on or off,
/// where the device can keep them (a CPU adapter); None without a device
/// or when texels are asked of a GPU, which keeps none (said on stderr).
/// A CPU adapter that cannot keep them, with TALUS_REQUIRE_GPU set, fails:
/// on lavapipe the texel path must run.
pub fn gpu_engine_with_texels(
    scenario: &Scenario,
    texels: bool,
) -> Option<talus::engine::gpu::GpuEngine> {
    gpu()?;
    let ctx = talus::engine::gpu::context::GpuContext::new_with_state_texels(texels)
        .unwrap_or_else(|e| panic!("{e}"));
    if ctx.state_texels != texels {
        let cpu_adapter = ctx.adapter.device_type == wgpu::DeviceType::Cpu;
        assert!(
            !(cpu_adapter && std::env::var_os("TALUS_REQUIRE_GPU").is_some()),
            "TALUS_REQUIRE_GPU is set, but the CPU adapter {} keeps no state texels",
            ctx.describe()
        );
        eprintln!(
            "GPU test part skipped: {} keeps no state texels",
            ctx.describe()
        );
        return None;
    }
    Some(talus::engine::gpu::GpuEngine::new(ctx, scenario).unwrap_or_else(|e| panic!("{e}")))
}

pub fn run_gpu(scenario: &Scenario) -> Option<RunRecord> {
    let mut engine = gpu_engine(scenario)?;
    Some(driver::run(scenario, &mut engine, |_| {}).unwrap_or_else(|e| panic!("{e}")))
}

/// Sphere-id pairs, smaller id first.
pub type Pairs = Vec<(usize, usize)>;

/// Overlapping pairs (smaller id first, sorted) of spheres given with their
/// ids, by brute force in f64; pairs within `margin_m` of touching are
/// returned apart as borderline (neither in contact nor clear).
pub fn overlapping_pairs(
    spheres: &[(usize, talus::physics::sphere::Sphere)],
    margin_m: f64,
) -> (Pairs, Pairs) {
    let (mut overlapping, mut borderline) = (Vec::new(), Vec::new());
    for (a, (i, si)) in spheres.iter().enumerate() {
        for (j, sj) in &spheres[a + 1..] {
            let gap = (si.position_m - sj.position_m).norm() - si.radius_m - sj.radius_m;
            let pair = ((*i).min(*j), (*i).max(*j));
            if gap.abs() < margin_m {
                borderline.push(pair);
            } else if gap < 0.0 {
                overlapping.push(pair);
            }
        }
    }
    overlapping.sort_unstable();
    borderline.sort_unstable();
    (overlapping, borderline)
}

/// packing-small's settled bed (LIGGGHTS' realization 0 final state: 1000
/// spheres, some 2200 contacts) as the spheres of a packing-small variant
/// written into `dir`, with its `duration_s = 0.8` replaced by `duration`.
pub fn settled_bed(dir: &Path, duration: &str) -> Scenario {
    use talus::refcodes::reference::{self, Storage};
    let bed = load(&reference_scenario("packing-small"));
    let settled = reference::load_in(&bed, talus::refcodes::Code::Liggghts, Storage::Ensemble)
        .unwrap_or_else(|e| panic!("{e}"))
        .record
        .final_state
        .spheres;
    let file = std::fs::File::create(dir.join("spheres.csv")).unwrap();
    talus::spheres::write_csv(file, &settled).unwrap();
    load(&variant(
        "packing-small",
        dir,
        &[
            (
                "count = 1000\nseed = 1\ndistribution = { kind = \"uniform\", min_m = 0.0016, max_m = 0.0024 }\n[particles.insertion]\nregion_min_m = [-0.02, -0.02, 0.01]\nregion_max_m = [0.02, 0.02, 0.09]",
                "file = \"spheres.csv\"",
            ),
            ("duration_s = 0.8", duration),
        ],
    ))
}

/// packing-poly cut to its first 0.3 s: the bed forming, contacts
/// appearing and vanishing, hundreds of neighbour-list builds.
pub fn bed_forming(dir: &Path) -> Scenario {
    load(&variant(
        "packing-poly",
        dir,
        &[
            ("duration_s = 1.0", "duration_s = 0.3"),
            ("snapshot_times_s = [0.5]", "snapshot_times_s = []"),
        ],
    ))
}

/// 20 spheres (r = 1.5 mm) on a 5 × 4 grid 5 mm above a floor with a
/// circular orifice (r = 6 mm) inside a box, thrown down at 2 m/s: the two
/// over the orifice fall through and are removed 12 mm below it, the others
/// bounce on the plate. 500 steps of 2e-5 s, sampled every 25.
const ORIFICE_TINY: &str = r#"
name = "orifice-tiny"
gravity_m_s2 = [0.0, 0.0, -9.81]
[domain]
min_m = [-0.02, -0.015, -0.015]
max_m = [0.02, 0.015, 0.03]
[materials.standard]
density_kg_m3 = 2500.0
youngs_modulus_pa = 5.0e6
poisson_ratio = 0.3
restitution = 0.5
friction = 0.5
[particles]
material = "standard"
file = "spheres.csv"
[[walls]]
name = "sides"
[walls.shape]
kind = "box"
min_m = [-0.02, -0.015, -0.015]
max_m = [0.02, 0.015, 0.03]
open_faces = ["-z", "+z"]
[[walls]]
name = "floor"
[walls.shape]
kind = "plane"
point_m = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 1.0]
hole = { kind = "circle", radius_m = 0.006 }
[discharge]
count_below_z_m = 0.0
remove_below_z_m = -0.012
[run]
dt_s = 2.0e-5
duration_s = 0.01
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = 5.0e-4
"#;

pub fn orifice_tiny(dir: &Path) -> PathBuf {
    let mut spheres = String::from("id,x_m,y_m,z_m,r_m,vx_m_s,vy_m_s,vz_m_s\n");
    let mut id = 0;
    for x in [-0.014, -0.007, 0.0, 0.007, 0.014] {
        for y in [-0.0105, -0.0035, 0.0035, 0.0105] {
            spheres.push_str(&format!("{id},{x},{y},0.005,0.0015,0.0,0.0,-2.0\n"));
            id += 1;
        }
    }
    std::fs::write(dir.join("spheres.csv"), spheres).unwrap();
    std::fs::write(dir.join("scenario.toml"), ORIFICE_TINY).unwrap();
    dir.join("scenario.toml")
}

/// Whether liggghts and yade are on PATH. scripts/test installs both (and
/// sets TALUS_REQUIRE_GPU): a missing one fails there, never skips.
pub fn reference_codes_present() -> bool {
    let present = ["liggghts", "yade"].iter().all(|code| {
        std::env::split_paths(&std::env::var_os("PATH").unwrap_or_default())
            .any(|dir| dir.join(code).is_file())
    });
    assert!(
        present || std::env::var_os("TALUS_REQUIRE_GPU").is_none(),
        "liggghts and yade are required (scripts/test installs them)"
    );
    present
}
