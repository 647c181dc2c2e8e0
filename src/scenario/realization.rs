//! Realizations of a setup: a chaotic case (a pour, a discharge) is judged
//! on an ensemble of K independent runs of the same physics, each from its
//! own initial cloud, never on one run.
//!
//! Realization k of a scenario is the scenario with:
//! - generated spheres: the same seed, size distribution and insertion
//!   region, drawn from ChaCha8 stream k of the seed (stream 0 is the
//!   scenario as written), so the radii and the positions are independent
//!   draws;
//! - spheres read from a file: the file's spheres, each with an extra
//!   initial velocity of `FILE_VELOCITY_KICK_M_S` in a direction drawn from
//!   stream k of `FILE_PERTURBATION_SEED`. The positions are kept, so no
//!   overlap is made; 1 mm/s is far below any speed a case's physics
//!   reaches under gravity in a step, yet separates a chaotic run from
//!   realization 0 within its first contacts.
//!
//! All three codes are given realization k's spheres (the exporters write
//! the loaded scenario's spheres), so the k-th run of each code starts from
//! the same state.

use super::distribution::SeededRng;
use super::insertion;
use crate::physics::sphere::Sphere;

/// The most realizations a case may declare (each is a run of every code).
pub const MAX_REALIZATIONS: u32 = 100;

/// The speed added to every sphere of a file-defined case in a realization
/// k >= 1.
pub const FILE_VELOCITY_KICK_M_S: f64 = 1e-3;

/// The seed of the file-defined cases' directions.
pub const FILE_PERTURBATION_SEED: u64 = 0x7a1_0005;

/// Adds realization k's velocity perturbation to the spheres of a file
/// group (nothing for k = 0). Group g draws from seed
/// FILE_PERTURBATION_SEED + g, so two file groups get independent kicks
/// (group 0's are those of a one-group scenario).
pub fn perturb_velocities(spheres: &mut [Sphere], realization: u32, group: usize) {
    if realization == 0 {
        return;
    }
    let seed = FILE_PERTURBATION_SEED + group as u64;
    let mut rng = SeededRng::for_realization(seed, realization);
    for s in spheres {
        s.velocity_m_s += FILE_VELOCITY_KICK_M_S * insertion::random_direction(&mut rng);
    }
}

/// The folder name of realization k in a stored ensemble: `r00`, `r01`, ...
pub fn folder_name(realization: u32) -> String {
    format!("r{realization:02}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::Vec3;

    #[test]
    fn realization_zero_is_the_file_and_others_differ_by_the_stated_speed() {
        let file = vec![Sphere::at_rest(Vec3::zeros(), 1e-3); 3];
        let mut zero = file.clone();
        perturb_velocities(&mut zero, 0, 0);
        assert_eq!(zero, file);
        let (mut one, mut two) = (file.clone(), file.clone());
        perturb_velocities(&mut one, 1, 0);
        perturb_velocities(&mut two, 2, 0);
        // The same realization of a second file group: its own kicks.
        let mut other_group = file.clone();
        perturb_velocities(&mut other_group, 1, 1);
        for ((a, b), c) in one.iter().zip(&two).zip(&other_group) {
            assert!((a.velocity_m_s.norm() - FILE_VELOCITY_KICK_M_S).abs() < 1e-15);
            assert_eq!(a.position_m, Vec3::zeros());
            assert!((a.velocity_m_s - b.velocity_m_s).norm() > 1e-6);
            assert!((a.velocity_m_s - c.velocity_m_s).norm() > 1e-6);
        }
    }

    #[test]
    fn realizations_of_a_seed_are_different_streams_and_zero_is_the_seed_itself() {
        let draw = |mut r: SeededRng| (0..4).map(|_| r.uniform()).collect::<Vec<_>>();
        assert_eq!(
            draw(SeededRng::new(1)),
            draw(SeededRng::for_realization(1, 0))
        );
        assert_ne!(
            draw(SeededRng::for_realization(1, 1)),
            draw(SeededRng::for_realization(1, 2))
        );
        assert_ne!(
            draw(SeededRng::new(1)),
            draw(SeededRng::for_realization(1, 1))
        );
    }
}
