//! Servo control of the top plate: a proportional–integral law on the plate force.
//!
//! `e = F − F_target` (F the force the grains exert on the plate); plate speed along `+z`
//! `v = kp·e + ki·∫e dt`, clamped to `±v_max`. The gain follows the stiffness the plate meets:
//! `kp = α/(Σkn·dt)` with `Σkn` the normal stiffness of the plate's contacts, so one step
//! removes the fraction `α` of the error if the packing behind the contacts were rigid (stable for
//! `α < 2`; 0.2 leaves a wide margin for the softer packing). The integral (time constant
//! 250 steps) removes the steady lag a proportional servo would keep while the specimen dilates
//! or contracts at a steady rate. The engine's own [`crate::engine::wall::WallMotion::Servo`] is
//! proportional only; this one is driven from the scenario between the force and integration
//! halves of each step.

use crate::engine::world::World;
use crate::engine::Vec3;

/// Fraction `α` of the force error one step removes against a rigid packing (`kp = α/(Σkn·dt)`).
pub const ALPHA: f64 = 0.2;
/// Integral time constant in steps (`ki = kp/(INTEGRAL_STEPS·dt)`).
pub const INTEGRAL_STEPS: f64 = 250.0;
/// Steps between re-evaluations of `Σkn` (and so of `kp`).
pub const GAIN_EVERY: u64 = 50;

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Servo {
    pub target: f64,
    pub v_max: f64,
    alpha: f64,
    integral: f64,
    kp: f64,
    count: u64,
}

impl Servo {
    pub fn new(target: f64, v_max: f64) -> Self {
        Servo {
            target,
            v_max,
            alpha: ALPHA,
            integral: 0.0,
            kp: 0.0,
            count: 0,
        }
    }

    /// Sets the plate's velocity for the coming integration (call after `compute_forces`).
    pub fn apply(&mut self, w: &mut World, top: usize) {
        let dt = w.params.dt;
        if self.count.is_multiple_of(GAIN_EVERY) || self.kp == 0.0 {
            let mut k = 0.0;
            let list = &w.wall_contacts;
            for (q, (&(_, wi), h)) in list.pairs.iter().zip(&list.hist).enumerate() {
                if wi as usize == top && list.touching(q) {
                    k += h.kn;
                }
            }
            if k > 0.0 {
                self.kp = self.alpha / (k * dt);
            } else if self.kp == 0.0 {
                // No contact yet: approach at the largest speed.
                self.kp = f64::INFINITY;
            }
        }
        self.count += 1;
        let e = w.walls[top].force.z - self.target;
        let kp = if self.kp.is_finite() { self.kp } else { 0.0 };
        let v = if self.kp.is_finite() {
            let ki = kp / (INTEGRAL_STEPS * dt);
            self.integral += e * dt;
            // Anti-windup: the integral alone never asks for more than v_max.
            let lim = self.v_max / ki;
            self.integral = self.integral.clamp(-lim, lim);
            (kp * e + ki * self.integral).clamp(-self.v_max, self.v_max)
        } else {
            -self.v_max
        };
        let vel = Vec3::new(0.0, 0.0, v);
        w.walls[top].vel = vel;
        w.walls[top].motion = crate::engine::wall::WallMotion::Velocity(vel);
    }
}
