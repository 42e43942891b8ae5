//! Inter-particle cohesion (`src/physics/contact/cohesion_constant.rs`) on every contact between
//! particles (not walls): an attraction `c·π·min(r1, r2)²` while they touch.

use super::{Effect, Model, Off};
use crate::physics::contact::Cohesion;

fn apply(m: &mut Model, stress: f64) {
    let which = m.particle_pairs();
    m.for_pairs(which, |l| l.cohesion = Some(Cohesion::Constant { stress }));
}

pub const EFFECT: Effect = Effect {
    name: "cohesion",
    parameter: "cohesive stress c",
    dim: Some(crate::units::Dim::Pressure),
    range: (0.0, 1e6),
    default: 2e4,
    log_scale: false,
    off: Off::Zero,
    physics: "src/physics/contact/cohesion_constant.rs",
    summary: "attraction c·π·min(r1,r2)² on particle contacts",
    apply,
};
