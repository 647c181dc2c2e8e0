//! The ensemble verdict: talus's K runs of a chaotic case against the two
//! reference codes' runs of the same K clouds, with a stated false-alarm
//! rate.
//!
//! Rule. Let T, Y, L be the per-realization values of a metric (ln of them
//! on the log scale) for talus, YADE and LIGGGHTS, with means t̄, ȳ, l̄.
//! The two references span the envelope [min(ȳ, l̄), max(ȳ, l̄)]: where
//! they differ, both are correct implementations of slightly different laws
//! (YADE's viscous damping is not LIGGGHTS' Tsuji form), so talus may lie
//! anywhere between them, plus a stated physics `margin` on either side.
//! Beyond that only chance may take talus's mean: against the reference R
//! on the side talus lies (the upper side: R is the larger mean),
//!     s = (t̄ − r̄ − margin) / SE,   SE² = s_T²/n_T + s_R²/n_R,
//! is compared with Student's t quantile t(1 − α_m/2, ν), ν by Welch and
//! Satterthwaite. The metric fails when s exceeds it on either side.
//!
//! False-alarm rate. For a correct engine (talus's values drawn from the
//! same distribution as a reference's), s on each side exceeds the quantile
//! with probability at most α_m/2 (the envelope and the margin only widen
//! it), so each metric fails with probability at most α_m. With α_m =
//! α / M over the M ensemble metrics of a validate run (Bonferroni), a
//! correct engine fails the run with probability at most α (thresholds.toml
//! states α, 0.01 unless it says otherwise). The rate is over realizations
//! of both talus and the references; with the stored references fixed, a
//! talus engine's rate scatters about it.
//!
//! Few realizations on one side (fewer than `MIN_OWN_SPREAD`: talus's in
//! the ci suite on lavapipe, or a reference code that stores one run): that
//! side's spread is taken to be the largest ensemble's of the three codes
//! (all run the same physics from the same kind of cloud), and ν = n − 1 of
//! that ensemble: a prediction interval. With no ensemble of 3 anywhere the
//! metric fails (there is no spread to judge by).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ContinuousCDF, StudentsT};

/// Realizations from which a side's own spread is used.
pub const MIN_OWN_SPREAD: usize = 3;

/// Mean, standard deviation and count of one code's values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub n: usize,
    pub mean: f64,
    /// Sample standard deviation (n − 1); 0 for one value.
    pub sd: f64,
}

impl Summary {
    pub fn of(values: &[f64]) -> Summary {
        let n = values.len();
        let mean = values.iter().sum::<f64>() / n as f64;
        let sd = if n > 1 {
            (values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt()
        } else {
            0.0
        };
        Summary { n, mean, sd }
    }

    /// Standard error of the mean.
    pub fn se(&self) -> f64 {
        self.sd / (self.n as f64).sqrt()
    }
}

/// The standard error of t̄ − r̄ and its degrees of freedom; a side with
/// fewer than `MIN_OWN_SPREAD` values takes `borrowed`'s spread.
pub fn difference_se(
    talus: &Summary,
    reference: &Summary,
    borrowed: Option<&Summary>,
) -> (f64, f64) {
    let own = |s: &Summary| s.n >= MIN_OWN_SPREAD;
    if own(talus) && own(reference) {
        let a = talus.sd.powi(2) / talus.n as f64;
        let b = reference.sd.powi(2) / reference.n as f64;
        let df = if a + b > 0.0 {
            (a + b).powi(2)
                / (a.powi(2) / (talus.n as f64 - 1.0) + b.powi(2) / (reference.n as f64 - 1.0))
        } else {
            (talus.n + reference.n - 2) as f64
        };
        return ((a + b).sqrt(), df.max(1.0));
    }
    let Some(source) = borrowed.filter(|b| own(b)) else {
        // No spread to judge by: a NaN error, which fails the metric.
        return (f64::NAN, 1.0);
    };
    let sd = |s: &Summary| if own(s) { s.sd } else { source.sd };
    let se =
        (sd(talus).powi(2) / talus.n as f64 + sd(reference).powi(2) / reference.n as f64).sqrt();
    (se, source.n as f64 - 1.0)
}

/// The largest of the ensembles, the spread a short side borrows.
pub fn spread_source<'a>(summaries: &[&'a Summary]) -> Option<&'a Summary> {
    summaries
        .iter()
        .copied()
        .filter(|s| s.n >= MIN_OWN_SPREAD)
        .max_by_key(|s| s.n)
}

/// Student's t quantile.
pub fn t_quantile(p: f64, df: f64) -> f64 {
    StudentsT::new(0.0, 1.0, df).expect("df > 0").inverse_cdf(p)
}

/// One side's test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SideTest {
    /// Which reference bounds this side ("YADE" or "LIGGGHTS").
    pub reference: String,
    /// (t̄ − r̄ − margin)/SE on the upper side, (r̄ − t̄ − margin)/SE on the
    /// lower one: how far beyond the envelope, in standard errors.
    pub statistic: f64,
    pub critical: f64,
    pub se: f64,
    pub df: f64,
}

/// The verdict of one ensemble metric.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EnsembleTest {
    pub talus: Summary,
    pub yade: Summary,
    pub liggghts: Summary,
    pub margin: f64,
    /// α_m: this metric's share of the run's false-alarm rate.
    pub alpha: f64,
    /// The side talus lies on (the larger statistic).
    pub binding: SideTest,
    pub passed: bool,
    /// Whether the summaries are of ln of the values.
    #[serde(default)]
    pub log_scale: bool,
}

/// Judges talus's values against the two references' (already on the
/// metric's scale). `alpha` is the metric's own false-alarm rate α_m.
pub fn envelope_test(
    talus: &[f64],
    yade: &[f64],
    liggghts: &[f64],
    margin: f64,
    alpha: f64,
) -> EnsembleTest {
    let (t, y, l) = (Summary::of(talus), Summary::of(yade), Summary::of(liggghts));
    let borrowed = spread_source(&[&t, &y, &l]).copied();
    let side = |reference: &'static str, r: &Summary, upper: bool| {
        let (se, df) = difference_se(&t, r, borrowed.as_ref());
        let distance = if upper {
            t.mean - r.mean
        } else {
            r.mean - t.mean
        };
        SideTest {
            reference: reference.to_string(),
            statistic: (distance - margin) / se,
            critical: t_quantile(1.0 - alpha / 2.0, df),
            se,
            df,
        }
    };
    let ((hi_name, hi), (lo_name, lo)) = if y.mean >= l.mean {
        (("YADE", &y), ("LIGGGHTS", &l))
    } else {
        (("LIGGGHTS", &l), ("YADE", &y))
    };
    let upper = side(hi_name, hi, true);
    let lower = side(lo_name, lo, false);
    // A NaN statistic (a zero spread with no difference) is no evidence of
    // a difference; an infinite one (zero spread, a difference) is.
    let fails = |s: &SideTest| s.statistic > s.critical;
    let passed = !fails(&upper)
        && !fails(&lower)
        && t.mean.is_finite()
        && upper.se.is_finite()
        && lower.se.is_finite();
    let binding = if upper.statistic.total_cmp(&lower.statistic).is_ge() {
        upper
    } else {
        lower
    };
    EnsembleTest {
        talus: t,
        yade: y,
        liggghts: l,
        margin,
        alpha,
        passed,
        binding,
        log_scale: false,
    }
}

/// The smallest shift of talus's mean that the test detects with 95 %
/// probability (one side, against reference `r`, normal approximation of
/// the power): (t(1 − α_m/2, ν) + t(0.95, ν)) SE.
pub fn minimum_detectable_effect(
    talus: &Summary,
    reference: &Summary,
    borrowed: Option<&Summary>,
    alpha: f64,
) -> f64 {
    let (se, df) = difference_se(talus, reference, borrowed);
    (t_quantile(1.0 - alpha / 2.0, df) + t_quantile(0.95, df)) * se
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn student_t_quantiles_are_the_tabulated_ones() {
        // Tables (e.g. Abramowitz & Stegun 26.10): t(0.975, 10) = 2.228,
        // t(0.995, 30) = 2.750, t(0.95, ∞) → 1.645.
        assert!((t_quantile(0.975, 10.0) - 2.2281).abs() < 1e-3);
        assert!((t_quantile(0.995, 30.0) - 2.7500).abs() < 1e-3);
        assert!((t_quantile(0.95, 1e6) - 1.6449).abs() < 1e-3);
    }

    #[test]
    fn a_summary_has_the_sample_mean_spread_and_standard_error() {
        // Worked by hand: mean 5, Σ(x − 5)² = 32, s = √(32/7) = 2.1381,
        // SE = s/√8 = 0.7559.
        let s = Summary::of(&[2.0, 4.0, 4.0, 4.0, 5.0, 5.0, 7.0, 9.0]);
        assert_eq!((s.n, s.mean), (8, 5.0));
        assert!((s.sd - (32.0f64 / 7.0).sqrt()).abs() < 1e-12, "{s:?}");
        assert!((s.se() - 0.755_928_946).abs() < 1e-9, "{}", s.se());
        // One value: no spread, a zero (not NaN) standard error.
        let one = Summary::of(&[3.0]);
        assert_eq!((one.sd, one.se()), (0.0, 0.0));
    }

    #[test]
    fn welch_degrees_of_freedom_fall_to_the_noisier_side() {
        // Unequal spreads and counts, worked by hand: s² 9 over 5 and 1
        // over 30 give ν = (1.8 + 1/30)² / (1.8²/4 + (1/30)²/29) = 4.149,
        // far from the pooled 33.
        let noisy = Summary {
            n: 5,
            mean: 0.0,
            sd: 3.0,
        };
        let quiet = Summary {
            n: 30,
            mean: 0.0,
            sd: 1.0,
        };
        let (se, df) = difference_se(&noisy, &quiet, None);
        assert!((df - 4.149_323_62).abs() < 1e-6, "ν = {df}");
        assert!((se - (1.8f64 + 1.0 / 30.0).sqrt()).abs() < 1e-12);
        // A side without spread leaves the other's n − 1.
        let flat = Summary {
            n: 16,
            mean: 0.0,
            sd: 0.0,
        };
        let spread = Summary {
            n: 16,
            mean: 0.0,
            sd: 2.0,
        };
        let (se, df) = difference_se(&flat, &spread, None);
        assert!(
            (df - 15.0).abs() < 1e-9 && (se - 0.5).abs() < 1e-12,
            "{se} {df}"
        );
        // Neither side spread: no standard error, the pooled 2n − 2.
        assert_eq!(difference_se(&flat, &flat, None), (0.0, 30.0));
    }

    #[test]
    fn welch_degrees_of_freedom_match_a_worked_example() {
        // Equal spreads and counts: ν = 2(n − 1); SE² = 2 s²/n.
        let a = Summary {
            n: 16,
            mean: 0.0,
            sd: 2.0,
        };
        let (se, df) = difference_se(&a, &a, None);
        assert!((df - 30.0).abs() < 1e-9 && (se - (8.0f64 / 16.0).sqrt()).abs() < 1e-12);
        // One talus run: the reference's spread, ν = n_R − 1; and the same
        // the other way round.
        let one = Summary {
            n: 1,
            mean: 0.0,
            sd: 0.0,
        };
        let (se, df) = difference_se(&one, &a, Some(&a));
        assert!((df - 15.0).abs() < 1e-9 && (se - (4.0f64 + 4.0 / 16.0).sqrt()).abs() < 1e-12);
        let (se, df) = difference_se(&a, &one, Some(&a));
        assert!((df - 15.0).abs() < 1e-9 && (se - (4.0f64 + 4.0 / 16.0).sqrt()).abs() < 1e-12);
        // Both short: a third code's ensemble, or no verdict.
        let (se, df) = difference_se(&one, &one, Some(&a));
        assert!((df - 15.0).abs() < 1e-9 && (se - 8.0f64.sqrt()).abs() < 1e-12);
        assert!(difference_se(&one, &one, None).0.is_nan());
    }

    #[test]
    fn a_mean_between_the_references_passes_and_one_beyond_by_many_errors_fails() {
        let around =
            |c: f64| -> Vec<f64> { (0..16).map(|k| c + 0.01 * (k as f64 - 7.5)).collect() };
        let (y, l) = (around(1.0), around(1.1));
        // Between: negative statistics on both sides.
        let between = envelope_test(&around(1.05), &y, &l, 0.0, 0.01);
        assert!(
            between.passed && between.binding.statistic < 0.0,
            "{between:?}"
        );
        // sd = 0.0476, SE of the difference 0.0168; 1.2 is 6 SE above L.
        let above = envelope_test(&around(1.2), &y, &l, 0.0, 0.01);
        assert!(
            !above.passed && above.binding.reference == "LIGGGHTS",
            "{above:?}"
        );
        assert!((above.binding.statistic - 0.1 / above.binding.se).abs() < 1e-9);
        // Two-sided at α = 0.01 with ν = 30: t(0.995, 30) = 2.750 (tables),
        // not the one-sided t(0.99, 30) = 2.457.
        assert!((above.binding.df - 30.0).abs() < 1e-9);
        assert!((above.binding.critical - 2.750).abs() < 1e-3, "{above:?}");
        // The same shift within a margin of 0.1 passes.
        assert!(envelope_test(&around(1.2), &y, &l, 0.1, 0.01).passed);
        // Below YADE, the lower side binds.
        let below = envelope_test(&around(0.9), &y, &l, 0.0, 0.01);
        assert!(!below.passed && below.binding.reference == "YADE");
        // A NaN among talus's values fails.
        let mut bad = around(1.05);
        bad[3] = f64::NAN;
        assert!(!envelope_test(&bad, &y, &l, 0.0, 0.01).passed);
    }

    #[test]
    fn a_talus_run_of_one_borrows_the_largest_references_spread() {
        // One talus value (`--realizations 1`, scripts/test's lavapipe run
        // has 2): the 16 of a reference give the spread and ν = 15.
        let around =
            |c: f64| -> Vec<f64> { (0..16).map(|k| c + 0.01 * (k as f64 - 7.5)).collect() };
        let (y, l) = (around(1.0), around(1.1));
        let one = envelope_test(&[1.05], &y, &l, 0.0, 0.01);
        assert!(one.passed && one.binding.se.is_finite(), "{one:?}");
        assert!((one.binding.df - 15.0).abs() < 1e-9, "{one:?}");
        // Far beyond: fails on the borrowed spread (s = 0.0476, SE 0.049).
        assert!(!envelope_test(&[1.5], &y, &l, 0.0, 0.01).passed);
    }

    #[test]
    fn the_false_alarm_rate_is_at_most_the_stated_one_for_equal_distributions() {
        // 20 000 draws of three ensembles of 16 normal values from one
        // distribution: the envelope test at α = 0.05 must fail at most 5 %
        // of the time (it is conservative: the envelope widens it).
        let mut rng = crate::scenario::distribution::SeededRng::new(7);
        let mut draw = || -> Vec<f64> { (0..16).map(|_| rng.normal()).collect() };
        let trials = 20_000;
        let failures = (0..trials)
            .filter(|_| !envelope_test(&draw(), &draw(), &draw(), 0.0, 0.05).passed)
            .count();
        let rate = failures as f64 / trials as f64;
        eprintln!("false-alarm rate at α = 0.05: {rate} of {trials}");
        // The one-sided half of a two-reference envelope: well below α, and
        // not zero (the test is not vacuous).
        assert!(rate < 0.05 && rate > 0.005, "false-alarm rate {rate}");
    }

    #[test]
    fn the_minimum_detectable_effect_is_detected_about_95_percent_of_the_time() {
        let mut rng = crate::scenario::distribution::SeededRng::new(11);
        let mut draw = |shift: f64| -> Vec<f64> { (0..16).map(|_| shift + rng.normal()).collect() };
        let unit = Summary {
            n: 16,
            mean: 0.0,
            sd: 1.0,
        };
        let mde = minimum_detectable_effect(&unit, &unit, None, 0.01);
        // (t(0.995, 30) + t(0.95, 30)) SE = (2.7500 + 1.6973) √(2/16), from
        // the tables.
        assert!(
            (mde - 4.4473 * (2.0f64 / 16.0).sqrt()).abs() < 1e-3,
            "{mde}"
        );
        let trials = 4000;
        let detected = (0..trials)
            .filter(|_| {
                let (y, l) = (draw(0.0), draw(0.0));
                !envelope_test(&draw(mde), &y, &l, 0.0, 0.01).passed
            })
            .count();
        // Against the larger of two reference means (the envelope's upper
        // edge) the power is a little below 95 %.
        let power = detected as f64 / trials as f64;
        eprintln!("power at the minimum detectable effect: {power} of {trials}");
        assert!((0.75..0.99).contains(&power), "power {power}");
    }
}
