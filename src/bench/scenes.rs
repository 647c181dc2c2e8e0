//! The bench's three scenes, each packing-poly scaled to N spheres
//! (footprint ∝ √N, the same column, so the bed and its contacts per sphere
//! are the same at any N):
//!
//! - `pour`: the first steps of the pour from the dilute insertion cloud:
//!   free fall, few listed partners, almost no contacts;
//! - `dense`: the settled bed (the pour's state after `SETTLE_STEPS`), at
//!   rest on the box floor under gravity: every contact live every step,
//!   where a DEM run spends most of its time;
//! - `discharge`: the same bed over a floor whose centred square orifice
//!   (half the box's side, as hopper-poly's 20 mm in 40 mm) is open from
//!   the first step: spheres flow, lists are rebuilt, spheres are removed.
//!
//! The settled bed is made once per (N, size distribution) and cached as a
//! sphere CSV; every engine and reference code then starts from the same
//! spheres.

use std::path::{Path, PathBuf};
use std::time::Instant;

use serde::Serialize;

use super::{BenchEngine, Psd};
use crate::engine::cpu::CpuEngine;
use crate::engine::gpu::context::GpuContext;
use crate::engine::gpu::GpuEngine;
use crate::engine::Engine;
use crate::error::{Error, Result};
use crate::metrics::contacts::Contacts;
use crate::physics::sphere::Sphere;
use crate::scenario::{GridKind, LoadOptions, Scenario};

#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Regime {
    /// The pour's first steps from the dilute cloud.
    Pour,
    /// The settled bed at rest under gravity.
    Dense,
    /// The settled bed draining through an open floor orifice.
    Discharge,
}

impl Regime {
    pub fn name(self) -> &'static str {
        match self {
            Regime::Pour => "pour",
            Regime::Dense => "dense",
            Regime::Discharge => "discharge",
        }
    }

    /// What the regime's table is about, for its heading.
    pub fn about(self) -> &'static str {
        match self {
            Regime::Pour => "the pour's first steps from the dilute insertion cloud",
            Regime::Dense => "the settled bed at rest under gravity, every contact live",
            Regime::Discharge => {
                "the settled bed draining through a square floor orifice half the box's side"
            }
        }
    }
}

/// Steps of the pour that settle the bed of the dense and discharge scenes
/// (0.5 s at dt = 2e-5 s: the last spheres land about 0.2 s in). Measured
/// at the end (the bench logs it): 4e-11 J of kinetic energy per sphere at
/// N = 1000 and 8000, 6e-13 at 2000, 2e-10 at 64000, against 8e-7 J that
/// a 2 mm sphere gains in a 1 mm fall: the beds are at rest.
pub const SETTLE_STEPS: u64 = 25_000;

const DT_S: f64 = 2.0e-5;

/// Half the side of the square footprint that holds N spheres of `psd` at
/// packing-poly's solid fraction per unit height.
fn footprint_half_m(n: usize, psd: Psd) -> f64 {
    let scale = (n as f64 / 2000.0 * psd.mean_cubed_radius_m3()
        / Psd::Narrow.mean_cubed_radius_m3())
    .sqrt();
    0.02 * scale
}

/// One scene: regime, size and talus's settings.
#[derive(Debug, Clone, Copy)]
pub struct Scene {
    pub regime: Regime,
    pub n: usize,
    pub psd: Psd,
    pub grid: GridKind,
    pub steps: u64,
    /// The Verlet skin as a fraction of the largest radius (None: the
    /// scenario default).
    pub skin_per_max_radius: Option<f64>,
}

impl Scene {
    /// The scenario file's text. `bed` is the sphere file of the dense and
    /// discharge scenes, relative to the scenario's folder.
    fn text(&self, bed: Option<&str>) -> String {
        let Scene {
            regime,
            n,
            psd,
            grid,
            steps,
            skin_per_max_radius,
        } = *self;
        let (r_min, r_max) = psd.radii_m();
        let half = footprint_half_m(n, psd);
        let (m, h) = (-half, half);
        let particles = match bed {
            None => format!(
                "count = {n}\nseed = 1\n\
                 distribution = {{ kind = \"uniform\", min_m = {r_min:e}, max_m = {r_max:e} }}\n\
                 [particles.insertion]\n\
                 region_min_m = [{m}, {m}, 0.01]\nregion_max_m = [{h}, {h}, 0.16]"
            ),
            // A settled bed's contacts carry their overlaps (a few per cent
            // of a radius): the file's default limit, 5 %, is for clouds.
            Some(file) => format!("file = \"{file}\"\nmax_initial_overlap = 0.5"),
        };
        // The pour's and the dense bed's box, floor at z = 0; the discharge
        // scene opens it below and closes it with a holed plate at z = 0.
        let (z_low, walls, discharge) = match regime {
            Regime::Pour | Regime::Dense => (
                -0.001,
                format!(
                    "[[walls]]\nname = \"box\"\n[walls.shape]\nkind = \"box\"\n\
                     min_m = [{m}, {m}, 0.0]\nmax_m = [{h}, {h}, 0.17]\nopen_faces = [\"+z\"]"
                ),
                String::new(),
            ),
            Regime::Discharge => (
                -0.035,
                format!(
                    "[[walls]]\nname = \"sides\"\n[walls.shape]\nkind = \"box\"\n\
                     min_m = [{m}, {m}, -0.035]\nmax_m = [{h}, {h}, 0.17]\n\
                     open_faces = [\"-z\", \"+z\"]\n\
                     [[walls]]\nname = \"floor\"\n[walls.shape]\nkind = \"plane\"\n\
                     point_m = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 1.0]\n\
                     hole = {{ kind = \"rectangle\", size_x_m = {h}, size_y_m = {h} }}"
                ),
                "[discharge]\ncount_below_z_m = 0.0\nremove_below_z_m = -0.03\n".to_string(),
            ),
        };
        let duration = steps as f64 * DT_S;
        format!(
            r#"# talus bench, {regime}: packing-poly scaled to {n} spheres ({psd:?} size distribution).
name = "bench-{regime}-{n}"
gravity_m_s2 = [0.0, 0.0, -9.81]
[domain]
min_m = [{lo}, {lo}, {z_low}]
max_m = [{hi}, {hi}, 0.17]
[materials.standard]
density_kg_m3 = 2500.0
youngs_modulus_pa = 5.0e6
poisson_ratio = 0.3
restitution = 0.5
friction = 0.5
[particles]
material = "standard"
{particles}
{walls}
{discharge}[run]
dt_s = {DT_S:e}
duration_s = {duration:e}
grid = "{grid}"
{skin}
[run.model]
kind = "hertz-mindlin"
[output]
sample_interval_s = {duration:e}
"#,
            regime = regime.name(),
            lo = -(half + 0.001),
            hi = half + 0.001,
            grid = grid.name(),
            skin = skin_per_max_radius
                .map(|f| format!("neighbour_skin_m = {:e}", f * r_max))
                .unwrap_or_default(),
        )
    }

    fn file_stem(&self) -> String {
        format!(
            "bench-{}-{}-{:?}-{}",
            self.regime.name(),
            self.n,
            self.psd,
            self.grid.name()
        )
        .to_lowercase()
    }

    /// Writes the scene's scenario (and, for a bed scene, its sphere file)
    /// into `dir` and returns the scenario's path. `bed` is the cached
    /// settled bed; the pour needs none.
    pub fn write(&self, bed: Option<&Path>, dir: &Path) -> Result<PathBuf> {
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        let stem = self.file_stem();
        let text = match (self.regime, bed) {
            (Regime::Pour, _) => self.text(None),
            (_, Some(bed)) => {
                let name = format!("{stem}-spheres.csv");
                let copy = dir.join(&name);
                std::fs::copy(bed, &copy).map_err(|e| Error::io(&copy, e))?;
                self.text(Some(&name))
            }
            (regime, None) => unreachable!("the {} scene needs a bed", regime.name()),
        };
        let path = dir.join(format!("{stem}.toml"));
        std::fs::write(&path, text).map_err(|e| Error::io(&path, e))?;
        Ok(path)
    }
}

/// The packing pour scaled to N spheres over `steps` steps, sampled only at
/// both ends (the pour scene).
pub fn scaled_packing(
    n: usize,
    psd: Psd,
    grid: GridKind,
    steps: u64,
    skin_per_max_radius: Option<f64>,
    dir: &Path,
) -> Result<PathBuf> {
    Scene {
        regime: Regime::Pour,
        n,
        psd,
        grid,
        steps,
        skin_per_max_radius,
    }
    .write(None, dir)
}

/// Where settled beds are cached: `$XDG_CACHE_HOME/talus/bench-beds`, else
/// `~/.cache/talus/bench-beds`, else the temporary folder's.
pub fn default_bed_cache() -> PathBuf {
    let base = std::env::var_os("XDG_CACHE_HOME")
        .filter(|v| !v.is_empty())
        .map(PathBuf::from)
        .or_else(|| std::env::var_os("HOME").map(|h| PathBuf::from(h).join(".cache")))
        .unwrap_or_else(std::env::temp_dir);
    base.join("talus").join("bench-beds")
}

/// The settled bed of N spheres of `psd`: the pour's state after
/// `SETTLE_STEPS`, made by `maker` (the CPU or GPU engine) the first time
/// and read from `cache` after. The file's name carries a hash of the pour's
/// scenario text, so a changed pour makes a new bed.
pub fn settled_bed(
    n: usize,
    psd: Psd,
    maker: BenchEngine,
    cache: &Path,
    log: &(dyn Fn(&str) + Sync),
) -> Result<PathBuf> {
    let pour = Scene {
        regime: Regime::Pour,
        n,
        psd,
        grid: GridKind::LinkedList,
        steps: SETTLE_STEPS,
        skin_per_max_radius: None,
    };
    let hash = crate::io::sha256_hex(pour.text(None).as_bytes());
    let bed = cache.join(format!("bed-{n}-{:?}-{}.csv", psd, &hash[..16]).to_lowercase());
    if bed.is_file() {
        return Ok(bed);
    }
    std::fs::create_dir_all(cache).map_err(|e| Error::io(cache, e))?;
    let work = tempfile::tempdir().map_err(|e| Error::io(&std::env::temp_dir(), e))?;
    let scenario = Scenario::load(&pour.write(None, work.path())?, LoadOptions::default())?;
    let started = Instant::now();
    let mut engine: Box<dyn Engine> = match maker {
        BenchEngine::Gpu => Box::new(GpuEngine::new(GpuContext::new()?, &scenario)?),
        _ => Box::new(CpuEngine::new(&scenario)?),
    };
    for _ in 0..SETTLE_STEPS {
        engine.step()?;
    }
    let sample = engine.sample()?;
    let spheres: Vec<(usize, Sphere)> = engine
        .spheres()?
        .into_iter()
        .enumerate()
        .map(|(row, (_, s))| (row, s))
        .collect();
    log(&format!(
        "settled a bed of {} spheres ({psd:?}) in {:.0} s on the {} engine: kinetic energy {:.2e} J per sphere, {:.2} contacts per sphere; cached as {}",
        spheres.len(),
        started.elapsed().as_secs_f64(),
        engine.name(),
        sample.kinetic_energy_j() / spheres.len().max(1) as f64,
        contacts_per_sphere(spheres.iter().map(|(_, s)| s)),
        bed.display()
    ));
    crate::io::write_atomically(&bed, |w| crate::spheres::write_csv(w, &spheres))?;
    Ok(bed)
}

/// Sphere–sphere contacts per sphere of a state (each contact counted at
/// both its spheres), found from positions by the metrics' own code, so
/// every engine and reference code is counted alike.
pub fn contacts_per_sphere<'a>(spheres: impl Iterator<Item = &'a Sphere>) -> f64 {
    let spheres: Vec<Sphere> = spheres.cloned().collect();
    if spheres.is_empty() {
        return 0.0;
    }
    let contacts = Contacts::find(&spheres, &[]);
    2.0 * contacts.pairs.len() as f64 / spheres.len() as f64
}
