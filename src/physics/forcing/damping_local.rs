//! Local non-viscous (Cundall) damping, ratio `d` (Table 1: 0.7).
//!
//! Applied to every component of the acceleration of every free body, exactly as YADE's
//! NewtonIntegrator (`cundallDamp`) so the two codes agree to round-off:
//!
//! `a_i ← a_i · (1 − d·sign(a_i · (v_i + ½·dt·a_i)))`, with `v` the velocity at the previous half
//! step, so `v_i + ½dt·a_i` estimates the velocity at the current step. This is PFC's
//! `F_d = −d·|F|·sign(v)` on the out-of-balance force `F = m·a`. `sign(0) = 0`: a body at rest with
//! zero force is undamped.
//!
//! For the rotation of aspherical bodies (clumps), whose integrator works on the torque, the torque
//! is damped instead: `T_i ← T_i · (1 − d·sign(T_i·ω_i))` (YADE with `exactAsphericalRot=True`).

use crate::engine::Vec3;

#[inline]
fn sign(x: f64) -> f64 {
    if x > 0.0 {
        1.0
    } else if x < 0.0 {
        -1.0
    } else {
        0.0
    }
}

/// Damps an acceleration `a` given the half-step velocity `v`.
#[inline]
pub fn damp_acceleration(d: f64, dt: f64, v: &Vec3, a: &mut Vec3) {
    if d == 0.0 {
        return;
    }
    for i in 0..3 {
        a[i] *= 1.0 - d * sign(a[i] * (v[i] + 0.5 * dt * a[i]));
    }
}

/// Damps a torque `t` given the angular velocity `w` (aspherical bodies).
#[inline]
pub fn damp_torque(d: f64, w: &Vec3, t: &mut Vec3) {
    if d == 0.0 {
        return;
    }
    for i in 0..3 {
        t[i] *= 1.0 - d * sign(t[i] * w[i]);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yade_figures() {
        // YADE.md: v = −1, F = +x gives 1.7·a; v = +1, F = +x gives 0.3·a (d = 0.7).
        let mut a = Vec3::new(1.0, 0.0, 0.0);
        damp_acceleration(0.7, 1e-6, &Vec3::new(-1.0, 0.0, 0.0), &mut a);
        assert!((a.x - 1.7).abs() < 1e-15);
        let mut a = Vec3::new(1.0, 0.0, 0.0);
        damp_acceleration(0.7, 1e-6, &Vec3::new(1.0, 0.0, 0.0), &mut a);
        assert!((a.x - 0.3).abs() < 1e-15);
    }
}
