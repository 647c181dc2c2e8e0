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
fn damped_impacts_restitute_e() {
    let s = common::load(&common::reference_scenario("collision-pair"));
    impact::check_damped(&s, &common::run_cpu(&s));
}
