//! The shared mathematics of contacts, walls and time integration. The CPU
//! engine calls these functions directly; the GPU shaders mirror them line by
//! line, so a change here is a change in both engines' physics.

pub mod contact;
pub mod hertz_mindlin;
pub mod hooke;
pub mod integrator;
pub mod law;
pub mod material;
pub mod relaxation;
pub mod sphere;
pub mod tangential_history;
pub mod timestep;
pub mod walls;

/// 3-vector of f64, SI units.
pub type Vec3 = nalgebra::Vector3<f64>;
