//! Time integration. Velocity Verlet in LIGGGHTS' split (`fix nve/sphere`):
//! half kick, drift, forces from the half-step velocities, half kick. Position
//! Verlet for the relaxation model, whose velocities are implicit.

use super::Vec3;

/// Moment of inertia of a solid sphere, kg m².
pub fn sphere_inertia_kg_m2(mass_kg: f64, radius_m: f64) -> f64 {
    0.4 * mass_kg * radius_m * radius_m
}

/// v += dt/2 · F/m, ω += dt/2 · T/I.
pub fn half_kick(
    velocity: &mut Vec3,
    angular_velocity: &mut Vec3,
    force: &Vec3,
    torque: &Vec3,
    inv_mass: f64,
    inv_inertia: f64,
    dt_s: f64,
) {
    let (dv, dw) = half_kick_increments(force, torque, inv_mass, inv_inertia, dt_s);
    *velocity += dv;
    *angular_velocity += dw;
}

/// What `half_kick` adds: (dt/2 · F/m, dt/2 · T/I). Two half kicks with the
/// same forces add the same increments, computed once.
#[inline]
pub fn half_kick_increments(
    force: &Vec3,
    torque: &Vec3,
    inv_mass: f64,
    inv_inertia: f64,
    dt_s: f64,
) -> (Vec3, Vec3) {
    (
        (0.5 * dt_s * inv_mass) * force,
        (0.5 * dt_s * inv_inertia) * torque,
    )
}

/// x += dt · v.
pub fn drift(position: &mut Vec3, velocity: &Vec3, dt_s: f64) {
    *position += dt_s * velocity;
}

/// x_next = 2x − x_prev + a dt².
pub fn position_verlet(position: &Vec3, previous: &Vec3, acceleration: &Vec3, dt_s: f64) -> Vec3 {
    2.0 * position - previous + acceleration * (dt_s * dt_s)
}
