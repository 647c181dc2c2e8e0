//! What a run produces, for every engine and every reader alike: the
//! series' samples, snapshots, trajectories, the whole record, and what
//! stopped a run. A leaf module: engines fill these, outputs write them,
//! metrics and reports read them, and none of those imports another for
//! them.

use serde::{Deserialize, Serialize};

use crate::physics::sphere::Sphere;

/// One row of `series.csv`: reductions over the whole system at time `t_s`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Sample {
    pub t_s: f64,
    pub ke_trans_j: f64,
    pub ke_rot_j: f64,
    /// Σ m g·(x − domain minimum corner), so it is ≥ 0 in a downward field.
    pub pe_grav_j: f64,
    /// Normal and tangential spring energy of all contacts.
    pub e_elastic_j: f64,
    pub n_contacts: u64,
    pub n_wall_contacts: u64,
    /// Largest δ/R* over sphere–sphere and sphere–wall contacts.
    pub overlap_max_rel: f64,
    /// Mass below the counting plane, removed spheres included.
    pub discharged_kg: f64,
    pub n_spheres: u64,
    /// Spheres that left the domain other than through the removal plane.
    pub n_lost: u64,
}

impl Sample {
    pub const HEADER: [&'static str; 11] = [
        "t_s",
        "ke_trans_J",
        "ke_rot_J",
        "pe_grav_J",
        "e_elastic_J",
        "n_contacts",
        "n_wall_contacts",
        "overlap_max_rel",
        "discharged_kg",
        "n_spheres",
        "n_lost",
    ];

    pub fn total_energy_j(&self) -> f64 {
        self.ke_trans_j + self.ke_rot_j + self.pe_grav_j + self.e_elastic_j
    }

    pub fn kinetic_energy_j(&self) -> f64 {
        self.ke_trans_j + self.ke_rot_j
    }

    pub fn record(&self) -> Vec<String> {
        vec![
            self.t_s.to_string(),
            self.ke_trans_j.to_string(),
            self.ke_rot_j.to_string(),
            self.pe_grav_j.to_string(),
            self.e_elastic_j.to_string(),
            self.n_contacts.to_string(),
            self.n_wall_contacts.to_string(),
            self.overlap_max_rel.to_string(),
            self.discharged_kg.to_string(),
            self.n_spheres.to_string(),
            self.n_lost.to_string(),
        ]
    }
}

/// One sphere's state at one sample time (trajectories.csv).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrajectoryPoint {
    pub t_s: f64,
    pub id: usize,
    pub sphere: Sphere,
}

/// The state of all spheres at a time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Snapshot {
    pub step: u64,
    pub t_s: f64,
    pub spheres: Vec<(usize, Sphere)>,
}

/// Everything a run produced.
#[derive(Debug, Clone)]
pub struct RunRecord {
    pub engine: String,
    pub device: String,
    pub samples: Vec<Sample>,
    pub snapshots: Vec<Snapshot>,
    pub final_state: Snapshot,
    pub trajectories: Vec<TrajectoryPoint>,
    /// Steps run (fewer than the scenario's when the run was stopped).
    pub steps: u64,
    pub wall_time_s: f64,
}

/// What stopped a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Violation {
    pub t_s: f64,
    /// The scenario id of the sphere, when one can be named.
    pub sphere: Option<usize>,
    pub what: String,
    pub likely_cause: String,
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
        match self.sphere {
            Some(id) => write!(f, "sphere {id} at t = {:.6e} s: {}", self.t_s, self.what)?,
            None => write!(f, "at t = {:.6e} s: {}", self.t_s, self.what)?,
        }
        write!(f, "; likely cause: {}", self.likely_cause)
    }
}
