//! Head-on impacts on the CPU engine against Hertz theory (see
//! common/impact.rs).

mod common;

use common::impact;

#[test]
fn elastic_sphere_pair_matches_hertz_contact_time_and_peak_overlap() {
    let s = common::load(&common::reference_scenario("collision-pair-elastic"));
    impact::check_elastic_pair(&s, &common::run_cpu(&s));
}

#[test]
fn elastic_sphere_wall_matches_hertz_contact_time_and_peak_overlap() {
    let s = common::load(&common::reference_scenario("collision-pair-elastic"));
    impact::check_elastic_wall(&s, &common::run_cpu(&s));
}

#[test]
fn damped_impacts_restitute_e_and_last_the_damped_hertz_time() {
    let s = common::load(&common::reference_scenario("collision-pair"));
    let record = common::run_cpu(&s);
    impact::check_damped(&s, &record);
    impact::check_damped_contact_times(&s, &record);
}

/// The law itself, integrated apart from the engines: LIGGGHTS' damping
/// restitutes exactly e (to 1e-6) for Hertz, and without damping the
/// contact lasts Hertz's t_c.
#[test]
fn the_damped_hertz_law_restitutes_e_and_reduces_to_hertz() {
    let (m, r, e_star) = (1e-4, 1e-3, 2.7e6);
    for e in [0.3, 0.5, 0.9] {
        let (_, restitution) = impact::damped_hertz(m, r, e_star, e, 1.0);
        assert!((restitution - e).abs() < 1e-6, "e = {e}: {restitution}");
    }
    let (t_c, restitution) = impact::damped_hertz(m, r, e_star, 1.0, 1.0);
    let hertz = impact::hertz(m, r, e_star, 1.0);
    assert!((restitution - 1.0).abs() < 1e-9);
    assert!(
        (t_c / hertz.contact_time_s - 1.0).abs() < 1e-6,
        "{t_c} against {}",
        hertz.contact_time_s
    );
}

/// thresholds.toml's theory bands of the impacts are theory ± 0.5 %, not
/// numbers fitted to a run: Hertz's t_c and δ_max for e = 1, the damped
/// law's contact times for e = 0.5.
#[test]
fn the_impact_theory_bands_are_centred_on_theory() {
    use talus::validate::thresholds::{Rule, Thresholds};
    let thresholds = Thresholds::load(&common::repo().join("reference/thresholds.toml")).unwrap();
    let band = |case: &str, metric: &str| -> (f64, f64) {
        thresholds.cases[case]
            .metrics
            .iter()
            .find(|(m, _)| m.name() == metric)
            .and_then(|(_, rule)| match rule {
                Rule::Single { theory, .. } => *theory,
                Rule::Ensemble { .. } => None,
            })
            .unwrap_or_else(|| panic!("{case}/{metric} has a theory band"))
    };
    let centred = |(lo, hi): (f64, f64), value: f64, what: &str| {
        let centre = 0.5 * (lo + hi);
        assert!(
            (centre / value - 1.0).abs() < 2e-5,
            "{what}: band centre {centre:e}, theory {value:e}"
        );
        assert!(((hi - lo) / value - 0.01).abs() < 1e-4, "{what}: ± 0.5 %");
    };
    let elastic = common::load(&common::reference_scenario("collision-pair-elastic"));
    let (e_star, mass) = impact::material(&elastic);
    let r = elastic.spheres[0].radius_m;
    let pair = impact::hertz(mass / 2.0, r / 2.0, e_star, 1.0);
    let wall = impact::hertz(mass, elastic.spheres[2].radius_m, e_star, 1.0);
    let e = "collision-pair-elastic";
    centred(
        band(e, "contact_time_pair_s"),
        pair.contact_time_s,
        "elastic pair t_c",
    );
    centred(
        band(e, "contact_time_wall_s"),
        wall.contact_time_s,
        "elastic wall t_c",
    );
    centred(
        band(e, "peak_overlap_pair_m"),
        pair.peak_overlap_m,
        "elastic pair δ_max",
    );
    centred(
        band(e, "peak_overlap_wall_m"),
        wall.peak_overlap_m,
        "elastic wall δ_max",
    );
    let damped = common::load(&common::reference_scenario("collision-pair"));
    let (pair, wall) = impact::damped_theory(&damped);
    centred(
        band("collision-pair", "contact_time_pair_s"),
        pair,
        "damped pair t_c",
    );
    centred(
        band("collision-pair", "contact_time_wall_s"),
        wall,
        "damped wall t_c",
    );
}

/// Restitution down to 0 (issue 26): the damping's β = ln e / √(ln²e + π²)
/// reaches −1 at e = 0, and both engines take it. The law restitutes a
/// small e as exactly as a large one (RK4 apart from the engines, 1e-6);
/// collision-pair run at e = 0.02 restitutes 0.02 within 1e-3 on each
/// engine, and at e = 0 nothing comes back: 4 ms on, the spheres part at
/// under 1e-3 of the impact speed (measured 2–4e-4: the spring at β = −1
/// is overdamped and lets go slowly).
#[test]
fn low_restitutions_restitute_e_and_zero_gives_no_rebound() {
    let (m, r, e_star) = (1e-4, 1e-3, 2.7e6);
    for e in [0.02, 0.05] {
        let (_, restitution) = impact::damped_hertz(m, r, e_star, e, 1.0);
        assert!((restitution - e).abs() < 1e-6, "e = {e}: {restitution}");
    }
    let original = common::reference_scenario("collision-pair");
    let text = std::fs::read_to_string(&original).unwrap();
    for e in [0.02, 0.0] {
        let dir = tempfile::tempdir().unwrap();
        std::fs::copy(
            original.with_file_name("spheres.csv"),
            dir.path().join("spheres.csv"),
        )
        .unwrap();
        let path = dir.path().join("scenario.toml");
        std::fs::write(
            &path,
            text.replace("restitution = 0.5", &format!("restitution = {e}"))
                // The strongly damped contacts last longer.
                .replace("duration_s = 1.0e-3", "duration_s = 4.0e-3")
                .replace("sample_interval_s = 5.0e-7", "sample_interval_s = 1.0e-4"),
        )
        .unwrap();
        let s = common::load(&path);
        assert_eq!(s.particle_materials[0].restitution, e);
        let mut runs = vec![("cpu", common::run_cpu(&s))];
        if let Some(record) = common::run_gpu(&s) {
            runs.push(("gpu", record));
        }
        for (engine, record) in &runs {
            let pair = common::final_velocity(record, 1).x - common::final_velocity(record, 0).x;
            let wall = common::final_velocity(record, 2).z;
            eprintln!("{engine}, e = {e}: pair {pair:.6}, wall {wall:.6}");
            assert!((pair - e).abs() <= 1e-3, "{engine}, e = {e}: pair {pair}");
            assert!((wall - e).abs() <= 1e-3, "{engine}, e = {e}: wall {wall}");
        }
    }
}
