//! Sphere-size distributions and the seeded random numbers behind them.
//! Determinism across machines: ChaCha8 is specified bit for bit, uniform
//! floats are built from its integers by hand, and transcendental functions
//! come from `libm` (pure Rust) rather than the platform's C library.

use rand_chacha::rand_core::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The one random stream of a scenario's setup.
pub struct SeededRng(ChaCha8Rng);

impl SeededRng {
    pub fn new(seed: u64) -> Self {
        SeededRng(ChaCha8Rng::seed_from_u64(seed))
    }

    /// Realization k of a seeded setup: ChaCha8's stream k of the same key.
    /// Stream 0 is `new(seed)`'s, so realization 0 is the scenario as
    /// written; distinct streams are independent by ChaCha's design.
    pub fn for_realization(seed: u64, realization: u32) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(u64::from(realization));
        SeededRng(rng)
    }

    /// Uniform in [0, 1), 53 random bits.
    pub fn uniform(&mut self) -> f64 {
        (self.0.next_u64() >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
    }

    /// Uniform in [lo, hi).
    pub fn uniform_in(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.uniform()
    }

    /// Standard normal by Box–Muller.
    pub fn normal(&mut self) -> f64 {
        let u1 = 1.0 - self.uniform(); // (0, 1]: ln stays finite
        let u2 = self.uniform();
        libm::sqrt(-2.0 * libm::log(u1)) * libm::cos(2.0 * std::f64::consts::PI * u2)
    }
}

/// A validated radius distribution, by number.
#[derive(Debug, Clone, PartialEq)]
pub enum SizeDistribution {
    /// Radius uniform in [min_m, max_m].
    Uniform { min_m: f64, max_m: f64 },
    /// ln r normal with median `median_m` and deviation `sigma`, truncated
    /// to [min_m, max_m] by rejection.
    Lognormal {
        median_m: f64,
        sigma: f64,
        min_m: f64,
        max_m: f64,
    },
    /// Radii with number fractions (mass weights are converted on load).
    Discrete {
        radii_m: Vec<f64>,
        number_fractions: Vec<f64>,
    },
}

impl SizeDistribution {
    /// Discrete distribution from mass weights: number ∝ mass / r³.
    pub fn discrete_by_mass(radii_m: Vec<f64>, mass_weights: &[f64]) -> Self {
        let counts: Vec<f64> = radii_m
            .iter()
            .zip(mass_weights)
            .map(|(r, w)| w / (r * r * r))
            .collect();
        Self::discrete_by_count(radii_m, &counts)
    }

    pub fn discrete_by_count(radii_m: Vec<f64>, count_weights: &[f64]) -> Self {
        let total: f64 = count_weights.iter().sum();
        SizeDistribution::Discrete {
            radii_m,
            number_fractions: count_weights.iter().map(|w| w / total).collect(),
        }
    }

    pub fn min_radius_m(&self) -> f64 {
        match self {
            SizeDistribution::Uniform { min_m, .. } | SizeDistribution::Lognormal { min_m, .. } => {
                *min_m
            }
            SizeDistribution::Discrete { radii_m, .. } => {
                radii_m.iter().copied().fold(f64::INFINITY, f64::min)
            }
        }
    }

    pub fn max_radius_m(&self) -> f64 {
        match self {
            SizeDistribution::Uniform { max_m, .. } | SizeDistribution::Lognormal { max_m, .. } => {
                *max_m
            }
            SizeDistribution::Discrete { radii_m, .. } => {
                radii_m.iter().copied().fold(0.0, f64::max)
            }
        }
    }

    /// Probability that an untruncated lognormal draw lands in [min, max];
    /// 1 for the other kinds. A tiny value makes rejection sampling hang.
    pub fn acceptance(&self) -> f64 {
        match *self {
            SizeDistribution::Lognormal {
                median_m,
                sigma,
                min_m,
                max_m,
            } => {
                let cdf = |r: f64| {
                    0.5 * (1.0
                        + libm::erf(libm::log(r / median_m) / (sigma * std::f64::consts::SQRT_2)))
                };
                cdf(max_m) - cdf(min_m)
            }
            _ => 1.0,
        }
    }

    pub fn sample(&self, rng: &mut SeededRng) -> f64 {
        match self {
            SizeDistribution::Uniform { min_m, max_m } => rng.uniform_in(*min_m, *max_m),
            SizeDistribution::Lognormal {
                median_m,
                sigma,
                min_m,
                max_m,
            } => loop {
                let r = median_m * libm::exp(sigma * rng.normal());
                if (*min_m..=*max_m).contains(&r) {
                    break r;
                }
            },
            SizeDistribution::Discrete {
                radii_m,
                number_fractions,
            } => {
                let u = rng.uniform();
                let mut cumulative = 0.0;
                for (r, p) in radii_m.iter().zip(number_fractions) {
                    cumulative += p;
                    if u < cumulative {
                        return *r;
                    }
                }
                *radii_m.last().expect("validated: at least one radius")
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn same_seed_same_stream() {
        let mut a = SeededRng::new(7);
        let mut b = SeededRng::new(7);
        for _ in 0..100 {
            assert_eq!(a.uniform().to_bits(), b.uniform().to_bits());
        }
    }

    #[test]
    fn uniform_radii_have_the_uniform_mean() {
        let d = SizeDistribution::Uniform {
            min_m: 1.0,
            max_m: 3.0,
        };
        let mut rng = SeededRng::new(1);
        let n = 200_000;
        let mean = (0..n).map(|_| d.sample(&mut rng)).sum::<f64>() / n as f64;
        // Standard error 1/√(3n) ≈ 1.3e-3; allow 4 of them.
        assert!((mean - 2.0).abs() < 5.2e-3, "mean {mean}");
    }

    #[test]
    fn lognormal_median_and_truncation() {
        let d = SizeDistribution::Lognormal {
            median_m: 2.0,
            sigma: 0.3,
            min_m: 1.0,
            max_m: 5.0,
        };
        let mut rng = SeededRng::new(3);
        let mut radii: Vec<f64> = (0..100_001).map(|_| d.sample(&mut rng)).collect();
        assert!(radii.iter().all(|r| (1.0..=5.0).contains(r)));
        radii.sort_by(f64::total_cmp);
        // The truncation is nearly symmetric in ln r, so the median stays ≈ 2.
        assert!(
            (radii[50_000] - 2.0).abs() < 0.01,
            "median {}",
            radii[50_000]
        );
    }

    #[test]
    fn mass_weights_become_number_fractions() {
        // Equal mass of r = 1 and r = 2: eight times as many small ones.
        let d = SizeDistribution::discrete_by_mass(vec![1.0, 2.0], &[1.0, 1.0]);
        let SizeDistribution::Discrete {
            number_fractions, ..
        } = d
        else {
            unreachable!()
        };
        approx::assert_relative_eq!(number_fractions[0], 8.0 / 9.0, max_relative = 1e-12);
    }
}
