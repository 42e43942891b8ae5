//! Linear normal spring, no tension: `Fn = kn·δ` for `δ > 0`, zero otherwise.
//!
//! Stiffness rules (fixed when the contact forms, so `kn` is constant over the contact's life):
//! - [`StiffnessRule::Pfc`] — PFC's deformability method, the paper's eq. (1): `kn = A·E*/L` with
//!   `A = π·min(r1, r2)²` and `L = r1 + r2`; for a sphere on a wall `A = π·r²`, `L = r`, so
//!   `kn = π·r·E*`. The paper words `L` as "the distance between the centres": at contact birth
//!   that distance is `r1 + r2` minus a vanishing overlap, and PFC uses `r1 + r2`, so we do too
//!   (the difference is of the order of the overlap, well under 1 % for these stiffnesses).
//! - [`StiffnessRule::Yade`] — YADE's `Ip2_FrictMat_FrictMat_FrictPhys` with both materials of
//!   modulus `E*`: `kn = 2·E*·r1·r2/(r1 + r2)`; on a wall YADE uses the sphere radius on both
//!   sides, giving `kn = E*·r`.

use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StiffnessRule {
    #[default]
    Pfc,
    Yade,
}

/// Normal stiffness for radii `r1`, `r2` (`None` = wall) and modulus `e_star` (Pa).
#[inline]
pub fn stiffness(rule: StiffnessRule, e_star: f64, r1: f64, r2: Option<f64>) -> f64 {
    match (rule, r2) {
        (StiffnessRule::Pfc, Some(r2)) => {
            let rmin = r1.min(r2);
            std::f64::consts::PI * rmin * rmin * e_star / (r1 + r2)
        }
        (StiffnessRule::Pfc, None) => std::f64::consts::PI * r1 * e_star,
        (StiffnessRule::Yade, Some(r2)) => 2.0 * e_star * r1 * r2 / (r1 + r2),
        (StiffnessRule::Yade, None) => e_star * r1,
    }
}

/// `Fn = kn·max(δ, 0)`.
#[inline]
pub fn force(kn: f64, overlap: f64) -> f64 {
    kn * overlap.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pfc_rule_matches_paper_formula() {
        // Two sand spheres of 0.5 mm, E* = 300 MPa: kn = π (0.5e-3)² 300e6 / 1e-3.
        let k = stiffness(StiffnessRule::Pfc, 300e6, 0.5e-3, Some(0.5e-3));
        assert!((k - std::f64::consts::PI * 0.25e-6 * 300e6 / 1e-3).abs() < 1e-9 * k);
        // The rubber example of the fibre issue: 0.5 mm rubber spheres, E* = 1.1 MPa ≈ 864 N/m.
        let kr = stiffness(StiffnessRule::Pfc, 1.1e6, 0.5e-3, Some(0.5e-3));
        assert!((kr - 863.9).abs() < 0.1);
        // Wall: π r E*.
        let kw = stiffness(StiffnessRule::Pfc, 1e6, 1e-3, None);
        assert!((kw - std::f64::consts::PI * 1e3).abs() < 1e-9);
    }

    #[test]
    fn yade_rule_is_harmonic_mean_of_e_r() {
        let k = stiffness(StiffnessRule::Yade, 1e6, 1e-3, Some(2e-3));
        let (a, b) = (1e6 * 1e-3, 1e6 * 2e-3);
        assert!((k - 2.0 * a * b / (a + b)).abs() < 1e-9);
    }

    #[test]
    fn no_tension() {
        assert_eq!(force(10.0, -1.0), 0.0);
        assert_eq!(force(10.0, 0.5), 5.0);
    }
}
