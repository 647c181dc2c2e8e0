//! Engines advance a scenario in time. They share one interface so the run
//! loop (`driver`), the outputs and the tests treat them alike: the CPU
//! engine here, the GPU engine beside it.

pub mod checkpoint;
pub mod choice;
pub mod cpu;
pub mod driver;
pub mod gpu;
pub mod safety;

use crate::error::Result;
use crate::physics::sphere::Sphere;
use crate::record::Sample;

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
