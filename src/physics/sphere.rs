//! The state of one sphere, as every engine, file and metric sees it.

use super::Vec3;

/// A sphere's full state, SI units.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Sphere {
    pub position_m: Vec3,
    pub radius_m: f64,
    pub velocity_m_s: Vec3,
    pub angular_velocity_rad_s: Vec3,
}

impl Sphere {
    pub fn at_rest(position_m: Vec3, radius_m: f64) -> Self {
        Sphere {
            position_m,
            radius_m,
            velocity_m_s: Vec3::zeros(),
            angular_velocity_rad_s: Vec3::zeros(),
        }
    }
}
