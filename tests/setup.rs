//! Scenario setup: seeded insertion is deterministic, and every scenario
//! the project ships loads.

mod common;

use talus::scenario::{LoadOptions, Scenario};

#[test]
fn insertion_is_the_same_for_any_thread_count() {
    let path = common::reference_scenario("packing-poly");
    let load = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| Scenario::load(&path, LoadOptions::default()).unwrap())
    };
    let one = load(1);
    assert_eq!(one.spheres.len(), 2000);
    assert_eq!(load(2).spheres, one.spheres);
}

/// The insertion uses only integer random numbers and `libm` (pure Rust),
/// so its output is the same on every machine. This fingerprint of
/// packing-poly's initial.csv catches a change of platform behaviour (or of
/// the algorithm, which also makes every stored reference stale).
#[test]
fn insertion_fingerprint_is_stable_across_machines() {
    let s = common::load(&common::reference_scenario("packing-poly"));
    let csv = talus::output::initial_csv_bytes(&s);
    let fingerprint = talus::io::sha256_hex(&csv);
    assert_eq!(
        fingerprint,
        include_str!("packing-poly-initial.sha256").trim()
    );
}

#[test]
fn every_reference_scenario_loads() {
    let mut n = 0;
    for entry in std::fs::read_dir(common::repo().join("reference")).unwrap() {
        let scenario = entry.unwrap().path().join("scenario.toml");
        if scenario.exists() {
            let s = common::load(&scenario);
            assert!(!s.spheres.is_empty());
            n += 1;
        }
    }
    assert!(n >= 5, "{n} reference scenarios");
}

#[test]
fn generated_spheres_follow_the_distribution_and_region() {
    let s = common::load(&common::reference_scenario("packing-poly"));
    let mean = s.spheres.iter().map(|x| x.radius_m).sum::<f64>() / 2000.0;
    // Uniform [1.6, 2.4] mm: mean 2 mm, standard error 0.8/√12/√2000 mm.
    assert!((mean - 0.002).abs() < 4.0 * 0.0008 / 12f64.sqrt() / 2000f64.sqrt());
    for x in &s.spheres {
        let (p, r) = (x.position_m, x.radius_m);
        assert!(p.x - r >= -0.02 && p.x + r <= 0.02 && p.y - r >= -0.02 && p.y + r <= 0.02);
        assert!(p.z - r >= 0.01 && p.z + r <= 0.16);
    }
}

#[test]
fn readme_example_is_the_packing_scenario() {
    let readme = std::fs::read_to_string(common::repo().join("README.md")).unwrap();
    let start = readme.find("```toml\n").expect("a TOML example") + "```toml\n".len();
    let end = start + readme[start..].find("```").unwrap();
    let scenario = std::fs::read_to_string(common::reference_scenario("packing-poly")).unwrap();
    assert_eq!(&readme[start..end], scenario, "README example out of date");
}
