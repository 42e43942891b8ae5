//! Viscous contact damping: a normal and a tangential dashpot in parallel with the springs.
//!
//! With the reduced mass `m* = m1·m2/(m1 + m2)` of the two bodies (`m* = m` against a wall), the
//! damping ratio `β` and the contact's current stiffnesses:
//! - normal: `Fd,n = −2β·√(m*·kn)·v_n` (resists approach and separation alike; the total normal
//!   force may become slightly attractive just before separation, as in the textbook linear
//!   spring–dashpot),
//! - tangential: `Fd,t = −2β·√(m*·ks)·v_t`, added to the shear spring while it sticks (below the
//!   Coulomb cap); a sliding contact dissipates by friction alone.
//!
//! For a linear spring (`kn` constant) a head-on impact then rebounds with the restitution
//! coefficient [`restitution`] `e = exp(−πβ/√(1 − β²))` after the contact duration
//! `π/(ω√(1 − β²))`, `ω = √(kn/m*)`. A damped oscillator's leapfrog is stable only for
//! `dt < (2/ω)(√(1 + β²) − β)`: the time step's stiffness is divided by [`dt_factor`]`²`.
//!
//! Switched on per material pair with `damping = { model = "viscous", ratio = 0.3 }`, or for every
//! pair of a direct-shear run by the effect line `viscous_damping = 0.3`.

use serde::{Deserialize, Serialize};

/// The damping slot of a pair law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Damping {
    /// Linear dashpots with damping ratio `ratio` (0 ≤ β < 1) of the critical value.
    Viscous { ratio: f64 },
}

/// Dashpot coefficient `2β√(m·k)` (N·s/m).
#[inline]
pub fn coefficient(ratio: f64, mass: f64, k: f64) -> f64 {
    2.0 * ratio * (mass * k).sqrt()
}

/// Restitution coefficient of a linear spring–dashpot impact, `exp(−πβ/√(1 − β²))`.
pub fn restitution(ratio: f64) -> f64 {
    (-std::f64::consts::PI * ratio / (1.0 - ratio * ratio).sqrt()).exp()
}

/// Factor `√(1 + β²) − β` by which damping shortens the stable leapfrog step.
pub fn dt_factor(ratio: f64) -> f64 {
    (1.0 + ratio * ratio).sqrt() - ratio
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limits() {
        assert_eq!(restitution(0.0), 1.0);
        assert_eq!(dt_factor(0.0), 1.0);
        // β = 0.6: e = exp(−0.6π/0.8) = exp(−3π/4).
        assert!((restitution(0.6) - (-0.75 * std::f64::consts::PI).exp()).abs() < 1e-15);
        assert!((coefficient(0.5, 4.0, 9.0) - 6.0).abs() < 1e-15);
    }
}
