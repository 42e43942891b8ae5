//! Friction between the specimen and the box: Coulomb friction μw on every particle–wall contact
//! (rings, bottom and top plates), which the model's box leaves frictionless
//! (`materials/table1.toml`). A laboratory box's rings are not frictionless, even lubricated:
//! ring friction carries part of the normal load past the shear plane and resists the dilation,
//! one of the known errors of the direct-shear test. The law is the contact's own Coulomb slider
//! (`src/physics/contact/tangential_coulomb.rs`); switched on after the assembly like the
//! particles' friction.

use super::{Effect, Model, Off};
use crate::physics::contact::Tangential;

fn apply(m: &mut Model, mu_w: f64) {
    let w = m.wall;
    m.for_pairs(
        move |a, b| (a == w) != (b == w),
        |l| {
            let Tangential::Coulomb { mu, .. } = &mut l.tangential;
            *mu = mu_w;
        },
    );
}

pub const EFFECT: Effect = Effect {
    name: "wall_friction",
    parameter: "friction coefficient μw of particle–wall contacts",
    dim: None,
    range: (0.0, 1.0),
    default: 0.2,
    log_scale: false,
    off: Off::Zero,
    physics: "src/physics/contact/tangential_coulomb.rs",
    summary: "Coulomb friction on the box's rings and plates (the model's box is frictionless)",
    apply,
};
