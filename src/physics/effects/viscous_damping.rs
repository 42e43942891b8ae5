//! Viscous contact damping (`src/physics/contact/damping_viscous.rs`) on every pair: normal and
//! tangential dashpots at a fraction β of the critical damping.

use super::{Effect, Model, Off};
use crate::physics::contact::Damping;

fn apply(m: &mut Model, ratio: f64) {
    m.for_pairs(
        |_, _| true,
        |l| l.damping = Some(Damping::Viscous { ratio }),
    );
}

pub const EFFECT: Effect = Effect {
    name: "viscous_damping",
    parameter: "damping ratio β",
    dim: None,
    range: (0.0, 0.9),
    default: 0.3,
    log_scale: false,
    off: Off::Zero,
    physics: "src/physics/contact/damping_viscous.rs",
    summary: "dashpots 2β√(m*k) in parallel with the normal and shear springs",
    apply,
};
