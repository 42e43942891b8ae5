//! Uniform gravity: acceleration `g` added to every free body before damping, as YADE's
//! NewtonIntegrator does with `dampGravity=True` (so free fall is damped too).

use crate::engine::Vec3;

/// Acceleration of a body with force `f` and inverse mass `inv_m` under gravity `g`.
#[inline]
pub fn acceleration(f: &Vec3, inv_m: f64, g: &Vec3) -> Vec3 {
    f * inv_m + g
}
