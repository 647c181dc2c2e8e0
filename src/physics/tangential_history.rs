//! LIGGGHTS' `tangential history` (`tangential_model_history.h`): a tangential
//! spring integrated from the relative tangential velocity, projected onto the
//! contact plane every step, capped by Coulomb's μ|Fn|; viscous damping only
//! while sticking.

use super::contact::{Coefficients, ContactKinematics};
use super::Vec3;

pub struct TangentialResponse {
    pub force_n: Vec3,
    pub shear_m: Vec3,
    pub elastic_energy_j: f64,
}

#[inline]
pub fn respond(
    k: &Coefficients,
    friction: f64,
    normal_force_n: f64,
    c: &ContactKinematics,
    shear_m: Vec3,
    dt_s: f64,
    update_history: bool,
) -> TangentialResponse {
    let mut shear = shear_m;
    if update_history {
        shear += c.tangential_velocity_m_s * dt_s;
        shear -= shear.dot(&c.normal) * c.normal;
    }
    let spring = -k.kt * shear;
    let spring_magnitude = k.kt * shear.norm();
    let coulomb_limit = friction * normal_force_n.abs();
    // coulomb_limit >= 0, so sliding implies a non-zero spring force.
    let force_n = if spring_magnitude > coulomb_limit {
        let sliding = spring * (coulomb_limit / spring_magnitude);
        if update_history {
            shear = -sliding / k.kt;
        }
        sliding
    } else {
        spring - k.gamma_t * c.tangential_velocity_m_s
    };
    TangentialResponse {
        force_n,
        shear_m: shear,
        elastic_energy_j: 0.5 * k.kt * shear.norm_squared(),
    }
}
