//! Hertz–Mindlin contact: a non-linear elastic normal force and an overlap-dependent shear
//! stiffness (no slip-history terms of the full Mindlin–Deresiewicz theory).
//!
//! With the effective radius `R* = r1·r2/(r1 + r2)` (`R* = r` against a wall) and the effective
//! modulus `E*` of the pair (`1/E* = (1 − ν1²)/E1 + (1 − ν2²)/E2`):
//! - normal force `Fn = 4/3·E*·√R*·δ^(3/2)` (no tension),
//! - tangent normal stiffness `kn = dFn/dδ = 2·E*·√(R*·δ)`, recomputed every step,
//! - shear stiffness `ks = kn · 2(1 − ν)/(2 − ν)` (Mindlin's ratio `8G*/2E*` for two bodies of
//!   one material; it replaces `kn/κ` of the tangential slot, whose `κ` is then unused) — the
//!   incremental shear spring and its Coulomb cap are otherwise those of [`super::tangential_coulomb`],
//! - stored energy `2/5·Fn·δ`.
//!
//! For the time step the stiffness is taken at an overlap of [`DT_OVERLAP`]`·R*`, well above the
//! overlaps of a quasi-static packing (`δ/R* ≈ (σ/E*)^(2/3)`, ~1e-3 for 100 kPa on 300 MPa) so the
//! step stays stable in impacts of that size.
//!
//! Switched on per material pair with `normal = { model = "hertz", e_star = "3 GPa", poisson = 0.25 }`,
//! or for the sand pairs of a direct-shear run by the effect line `hertz_mindlin = "3 GPa"`.

/// Overlap, as a fraction of `R*`, at which the time step's stiffness is evaluated.
pub const DT_OVERLAP: f64 = 0.02;

/// Effective radius (`r2 = None` for a wall).
#[inline]
pub fn effective_radius(r1: f64, r2: Option<f64>) -> f64 {
    match r2 {
        Some(r2) => r1 * r2 / (r1 + r2),
        None => r1,
    }
}

/// `Fn = 4/3·E*·√R*·δ^(3/2)` for `δ > 0`, zero otherwise.
#[inline]
pub fn force(e_star: f64, rstar: f64, overlap: f64) -> f64 {
    if overlap <= 0.0 {
        return 0.0;
    }
    4.0 / 3.0 * e_star * (rstar * overlap).sqrt() * overlap
}

/// Tangent normal stiffness `2·E*·√(R*·δ)`.
#[inline]
pub fn stiffness(e_star: f64, rstar: f64, overlap: f64) -> f64 {
    2.0 * e_star * (rstar * overlap.max(0.0)).sqrt()
}

/// Mindlin's ratio of shear to normal stiffness, `2(1 − ν)/(2 − ν)`.
#[inline]
pub fn shear_ratio(poisson: f64) -> f64 {
    2.0 * (1.0 - poisson) / (2.0 - poisson)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stiffness_is_the_derivative_of_the_force() {
        // Central difference of Fn against the closed-form kn; the step 1e-9·δ leaves a
        // truncation error of order (h/δ)² ≈ 1e-18 and round-off of order 1e-16/1e-9 = 1e-7.
        let (e, r, d) = (3e9, 0.25e-3, 2e-6);
        let h = 1e-9 * d;
        let fd = (force(e, r, d + h) - force(e, r, d - h)) / (2.0 * h);
        assert!((fd / stiffness(e, r, d) - 1.0).abs() < 1e-6);
    }

    #[test]
    fn force_follows_the_three_halves_power() {
        // Doubling δ multiplies Fn by 2^1.5 exactly (up to round-off).
        let f1 = force(1e9, 1e-3, 1e-6);
        let f2 = force(1e9, 1e-3, 2e-6);
        assert!((f2 / f1 - 2f64.powf(1.5)).abs() < 1e-12);
        assert_eq!(force(1e9, 1e-3, -1e-6), 0.0);
        // ν = 0.25: 2·0.75/1.75 = 6/7.
        assert!((shear_ratio(0.25) - 6.0 / 7.0).abs() < 1e-15);
    }
}
