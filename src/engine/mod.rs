//! Engines advance a scenario in time. They share one interface so the run
//! loop (`driver`), the outputs and the tests treat them alike: the CPU
//! engine here, the GPU engine beside it.

pub mod checkpoint;
pub mod cpu;
pub mod driver;
pub mod gpu;
pub mod safety;

use crate::error::Result;
use crate::spheres::Sphere;

/// One row of `series.csv`: reductions over the whole system at time `t_s`.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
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

/// What the run loop needs from an engine.
pub trait Engine {
    /// Short name for logs and metadata, e.g. "cpu".
    fn name(&self) -> String;
    /// The hardware it runs on, for logs and metadata.
    fn device(&self) -> String;
    /// Advances one time step.
    fn step(&mut self) -> Result<()>;
    fn set_wall_enabled(&mut self, wall: usize, enabled: bool);
    /// Reductions at the current time.
    fn sample(&mut self) -> Result<Sample>;
    /// The spheres still in the simulation, with their ids.
    fn spheres(&mut self) -> Result<Vec<(usize, Sphere)>>;
    /// The largest speed of a sphere still in the simulation (m/s), at the
    /// current time: for the safety check, which reads every sphere back
    /// only when this or the sample shows something wrong.
    fn fastest_speed_m_s(&mut self) -> Result<f64>;
    /// The complete state, for a checkpoint.
    fn save_state(&mut self) -> Result<checkpoint::EngineState>;
    /// Puts back a state `save_state` gave, on an engine made from the same
    /// scenario.
    fn restore_state(&mut self, state: &checkpoint::EngineState) -> Result<()>;
}
