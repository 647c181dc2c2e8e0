//! The `[run]` table: time step, duration, contact model, limits.

use super::Validator;
use crate::error::InputError;
use crate::physics::law::ContactLaw;
use crate::physics::tangential_history::TangentialLaw;
use crate::physics::timestep::MAX_RAYLEIGH_FRACTION;
use crate::scenario::spec::*;
use crate::scenario::*;

impl Validator<'_> {
    /// The run's settings and the steps per sample. One rule for every
    /// command (check, run, export): the sample interval is a whole number
    /// of time steps and the duration a whole number of sample intervals;
    /// `dt_s = "auto"` takes the largest step at most `rayleigh_fraction`
    /// of the Rayleigh time that divides the sample interval (the rounding
    /// is kept in `dt_auto_limit_s`, and `talus check` shows it).
    pub(super) fn run(
        &self,
        r: &RunSpec,
        sample_interval: f64,
        rayleigh_s: f64,
        (min_radius_m, max_radius_m): (f64, f64),
        options: LoadOptions,
    ) -> Result<(RunSettings, u64), InputError> {
        let duration = self.positive("run.duration_s", r.duration_s)?;
        let fraction = self.positive("run.rayleigh_fraction", r.rayleigh_fraction)?;
        if fraction > MAX_RAYLEIGH_FRACTION {
            return Err(self.err(
                "run.rayleigh_fraction",
                format!("{fraction} is above the limit {MAX_RAYLEIGH_FRACTION}"),
                format!("give a fraction <= {MAX_RAYLEIGH_FRACTION}"),
            ));
        }
        let (dt_s, dt_is_auto) = match r.dt_s {
            TimeStepSpec::Auto => {
                let steps_per_sample = (sample_interval / (fraction * rayleigh_s)).ceil().max(1.0);
                (sample_interval / steps_per_sample, true)
            }
            TimeStepSpec::Seconds(dt) => (self.positive("run.dt_s", dt)?, false),
        };
        let limit = MAX_RAYLEIGH_FRACTION * rayleigh_s;
        let model = self.model(&r.model)?;
        // The relaxation model has no contact stiffness: no Rayleigh limit.
        if dt_s > limit && !options.force_dt && !model.is_relaxation() {
            return Err(self.err("run.dt_s", format!("dt = {dt_s:e} s is above the stability limit {limit:e} s ({MAX_RAYLEIGH_FRACTION} × Rayleigh time {rayleigh_s:e} s)"), format!("use dt_s <= {limit:e}, dt_s = \"auto\", or pass --force")));
        }
        let steps_per_sample = (sample_interval / dt_s).round();
        if steps_per_sample < 1.0
            || (steps_per_sample * dt_s - sample_interval).abs() > 1e-6 * sample_interval
        {
            return Err(self.err(
                "output.sample_interval_s",
                format!("{sample_interval} s is not a whole number of time steps of {dt_s} s"),
                format!(
                    "make the interval a multiple of run.dt_s, e.g. {} s",
                    steps_per_sample.max(1.0) * dt_s
                ),
            ));
        }
        let intervals = duration / sample_interval;
        if intervals.round() < 1.0 || (intervals - intervals.round()).abs() > 1e-6 * intervals {
            return Err(self.err(
                "run.duration_s",
                format!(
                    "{duration} s is not a whole number of sample intervals ({sample_interval} s)"
                ),
                format!(
                    "give a multiple of output.sample_interval_s, e.g. {} s",
                    intervals.round().max(1.0) * sample_interval
                ),
            ));
        }
        let steps = intervals.round() * steps_per_sample;
        if steps > MAX_STEPS as f64 {
            return Err(self.err(
                "run.duration_s",
                format!("{steps:.3e} time steps of {dt_s:e} s"),
                format!(
                    "give at most {MAX_STEPS:e} steps: a shorter duration or a longer run.dt_s"
                ),
            ));
        }
        if r.max_contacts_per_particle > MAX_CONTACT_SLOTS {
            return Err(self.err(
                "run.max_contacts_per_particle",
                format!("{} slots per sphere", r.max_contacts_per_particle),
                format!("give at most {MAX_CONTACT_SLOTS} (a size ratio of 1:10 needs about 450)"),
            ));
        }
        if r.max_contacts_per_particle == 0 {
            return Err(self.err(
                "run.max_contacts_per_particle",
                "0 slots",
                "give at least 1 (24 suits size ratios up to about 1:2)",
            ));
        }
        let settings = RunSettings {
            dt_s,
            dt_is_auto,
            dt_auto_limit_s: dt_is_auto.then_some(fraction * rayleigh_s),
            steps: steps as u64,
            model,
            tangential: match r.model {
                ModelSpec::HertzMindlin { tangential } | ModelSpec::Hooke { tangential, .. } => {
                    tangential.into()
                }
                ModelSpec::Relaxation { .. } => TangentialLaw::Liggghts,
            },
            grid: r.grid,
            max_contacts_per_particle: r.max_contacts_per_particle,
            neighbour_skin_m: match r.neighbour_skin_m {
                Some(skin) => self.non_negative("run.neighbour_skin_m", skin)?,
                None => DEFAULT_SKIN_PER_MAX_RADIUS * max_radius_m,
            },
            max_speed_m_s: match r.max_speed_m_s {
                Some(v) => self.positive("run.max_speed_m_s", v)?,
                None => 0.5 * min_radius_m / dt_s,
            },
            max_overlap_per_radius: match r.max_overlap_per_radius {
                Some(v) => self.positive("run.max_overlap_per_radius", v)?,
                None => crate::physics::contact::MAX_OVERLAP_PER_RADIUS,
            },
        };
        Ok((settings, steps_per_sample as u64))
    }

    pub(super) fn model(&self, m: &ModelSpec) -> Result<Model, InputError> {
        Ok(match *m {
            ModelSpec::HertzMindlin { .. } => Model::Dem(ContactLaw::HertzMindlin),
            ModelSpec::Hooke {
                characteristic_velocity_m_s,
                ..
            } => Model::Dem(ContactLaw::Hooke {
                characteristic_velocity_m_s: self.positive(
                    "run.model.characteristic_velocity_m_s",
                    characteristic_velocity_m_s,
                )?,
            }),
            ModelSpec::Relaxation {
                iterations,
                relaxation_factor,
            } => {
                if iterations == 0 {
                    return Err(self.err(
                        "run.model.iterations",
                        "0 iterations",
                        "give at least 1",
                    ));
                }
                let f = self.positive("run.model.relaxation_factor", relaxation_factor)?;
                if f > 1.0 {
                    return Err(self.err(
                        "run.model.relaxation_factor",
                        format!("{f} over-relaxes (above 1)"),
                        "give a factor in (0, 1]",
                    ));
                }
                Model::Relaxation {
                    iterations,
                    relaxation_factor: f,
                }
            }
        })
    }
}
