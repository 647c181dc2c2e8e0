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

#[cfg(test)]
mod tests {
    use super::*;

    /// Position Verlet is exact for a constant acceleration: a thrown body
    /// follows x0 + v0 t + a t²/2 step after step, to round-off. (The
    /// relaxation model's integrator; the impacts run velocity Verlet.)
    #[test]
    fn position_verlet_follows_a_parabola_exactly() {
        let (x0, v0, a, dt) = (
            Vec3::new(0.1, 0.2, 0.3),
            Vec3::new(1.0, 0.5, 2.0),
            Vec3::new(0.0, 0.0, -9.81),
            1e-3,
        );
        let exact = |t: f64| x0 + v0 * t + 0.5 * a * t * t;
        let (mut previous, mut x) = (exact(-dt), exact(0.0));
        for k in 1..=1000 {
            let next = position_verlet(&x, &previous, &a, dt);
            (previous, x) = (x, next);
            let expected = exact(k as f64 * dt);
            // Round-off grows as k² ε |x| in position Verlet: 1e-12 m by
            // step 914 (measured); a wrong sign or term is off by mm.
            assert!(
                (x - expected).norm() < 1e-9,
                "step {k}: {x:?} vs {expected:?}"
            );
        }
    }
}
