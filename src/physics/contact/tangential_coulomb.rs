//! Incremental linear shear spring with a Coulomb cap (paper eq. (2), (4)):
//! `Fs ← Fs − ks·v_t·dt`, then `|Fs| ≤ μ·Fn` by scaling `Fs` back onto the cone.
//!
//! `Fs` here is the elastic shear force in YADE's sign (acting on body 2); the spring is rotated
//! with the contact by the caller before the increment.

use crate::engine::Vec3;

/// One step of the spring; `vt` is the tangential relative velocity of body 2 w.r.t. body 1.
#[inline]
pub fn update(shear: &mut Vec3, vt: &Vec3, ks: f64, mu: f64, fn_mag: f64, dt: f64) {
    *shear -= vt * (ks * dt);
    let max_sq = (fn_mag * mu) * (fn_mag * mu);
    let sq = shear.norm_squared();
    if sq > max_sq {
        let ratio = max_sq.sqrt() / sq.sqrt();
        *shear *= ratio;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spring_then_cap() {
        let mut s = Vec3::zeros();
        update(&mut s, &Vec3::new(1.0, 0.0, 0.0), 100.0, 0.5, 10.0, 1e-3);
        assert!((s.x + 0.1).abs() < 1e-15);
        for _ in 0..100 {
            update(&mut s, &Vec3::new(1.0, 0.0, 0.0), 100.0, 0.5, 10.0, 1e-3);
        }
        assert!((s.norm() - 5.0).abs() < 1e-12);
    }
}
