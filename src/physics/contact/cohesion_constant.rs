//! Inter-particle cohesion: a constant attractive force while two bodies touch.
//!
//! `F_c = c·A` with the cohesive stress `c` and the contact area of the PFC stiffness rule,
//! `A = π·min(r1, r2)²` (`π·r²` against a wall). The normal force becomes `Fn = Fn,elastic − F_c`,
//! so a contact can carry tension up to `F_c` and two bodies pulled apart separate when the pull
//! exceeds `F_c` (the pull-off force); a body at rest on a support compresses the contact by
//! `(W + F_c)/kn` for a linear spring. The attraction acts only while the spheres overlap (no
//! range beyond contact); friction is capped by the elastic part `μ·Fn,elastic`.
//!
//! Switched on per material pair with `cohesion = { model = "constant", stress = "20 kPa" }`, or
//! for every particle pair of a direct-shear run by the effect line `cohesion = "20 kPa"`.

use serde::{Deserialize, Serialize};

/// The cohesion slot of a pair law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Cohesion {
    /// `F_c = c·π·min(r1, r2)²`.
    Constant {
        #[serde(deserialize_with = "crate::units::with::pressure")]
        stress: f64,
    },
}

/// The pull-off force `c·π·min(r1, r2)²` (`r2 = None` for a wall).
#[inline]
pub fn pull_off(stress: f64, r1: f64, r2: Option<f64>) -> f64 {
    let r = r2.map_or(r1, |r2| r1.min(r2));
    stress * std::f64::consts::PI * r * r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn area_of_the_smaller_sphere() {
        let f = pull_off(1e4, 1e-3, Some(0.5e-3));
        assert!((f - 1e4 * std::f64::consts::PI * 0.25e-6).abs() < 1e-15);
        assert_eq!(pull_off(1e4, 1e-3, None), 1e4 * std::f64::consts::PI * 1e-6);
    }
}
