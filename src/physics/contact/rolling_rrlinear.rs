//! Rolling resistance, PFC's "rrlinear" form: a linear elastic rolling spring with a
//! Coulomb-like cap, acting as a pure couple between the two bodies (no force).
//!
//! - effective rolling radius `R̄ = r1·r2/(r1 + r2)` between spheres, `R̄ = r` against a wall;
//! - rolling stiffness `kr = ks·R̄²` (the contact's shear stiffness, fixed at birth);
//! - increment: `M ← M − kr·Δθ_b`, with `Δθ_b = dt·(ω2 − ω1)` minus its component along the
//!   normal (the twist is not resisted);
//! - cap: `|M| ≤ μr·R̄·Fn` (scaled back onto the cap when exceeded, like the shear spring).
//!
//! `M` is the moment acting on body 2; body 1 receives `−M`. Before the increment the spring is
//! carried with the contact (rotated by the same small rotation as the shear force, by the caller)
//! and projected onto the new tangent plane, so it stays a bending moment.
//!
//! Switched on per material pair with `rolling = { model = "rrlinear", mu_r = 0.05 }`, or for every
//! pair of a direct-shear run with one line (`rolling_resistance = 0.05`).

use crate::engine::Vec3;
use serde::{Deserialize, Serialize};

/// The rolling-resistance slot of a pair law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Rolling {
    /// PFC rrlinear: `kr = ks·R̄²`, `|M| ≤ μr·R̄·Fn`.
    Rrlinear { mu_r: f64 },
}

/// Effective rolling radius of a contact (`r2 = None` for a wall).
#[inline]
pub fn effective_radius(r1: f64, r2: Option<f64>) -> f64 {
    match r2 {
        Some(r2) => r1 * r2 / (r1 + r2),
        None => r1,
    }
}

/// Rolling stiffness `kr = ks·R̄²`.
#[inline]
pub fn stiffness(ks: f64, rbar: f64) -> f64 {
    ks * rbar * rbar
}

/// Largest rolling moment `μr·R̄·Fn` (zero without compression).
#[inline]
pub fn limit(mu_r: f64, rbar: f64, fn_mag: f64) -> f64 {
    mu_r * rbar * fn_mag.max(0.0)
}

/// One step of the rolling spring `m` (moment on body 2): `rel_omega = ω2 − ω1`, `n` the contact
/// normal, `kr` from [`stiffness`], `cap` from [`limit`]. Returns the elastic energy `½|M|²/kr`.
#[inline]
pub fn update(m: &mut Vec3, rel_omega: &Vec3, n: &Vec3, kr: f64, cap: f64, dt: f64) -> f64 {
    // Keep the spring in the tangent plane of the current normal.
    *m -= n * n.dot(m);
    let dtheta = (rel_omega - n * n.dot(rel_omega)) * dt;
    *m -= dtheta * kr;
    let sq = m.norm_squared();
    if sq > cap * cap && sq > 0.0 {
        *m *= cap / sq.sqrt();
    }
    if kr > 0.0 {
        0.5 * m.norm_squared() / kr
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elastic_then_capped() {
        let n = Vec3::new(0.0, 0.0, 1.0);
        let mut m = Vec3::zeros();
        // ω2 − ω1 = 1 rad/s about x, dt = 1e-3: Δθ = 1e-3; kr = 100·0.5² = 25.
        let (kr, cap) = (stiffness(100.0, 0.5), limit(0.1, 0.5, 10.0));
        update(&mut m, &Vec3::new(1.0, 0.0, 0.0), &n, kr, cap, 1e-3);
        assert!((m.x + 25e-3).abs() < 1e-15);
        // The twist (about n) is not resisted.
        let before = m;
        update(&mut m, &Vec3::new(0.0, 0.0, 7.0), &n, kr, cap, 1e-3);
        assert_eq!(m, before);
        for _ in 0..1000 {
            update(&mut m, &Vec3::new(1.0, 0.0, 0.0), &n, kr, cap, 1e-3);
        }
        // Cap μr·R̄·Fn = 0.1·0.5·10 = 0.5 N·m.
        assert!((m.norm() - 0.5).abs() < 1e-12);
    }
}
