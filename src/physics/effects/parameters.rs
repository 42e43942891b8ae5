//! The model's own parameters that a diagnosis may re-tune before it blames missing physics:
//! the same shape as an effect (parameter, range, default, what it changes), set in the
//! `[parameters]` table of a direct-shear run file:
//!
//! ```toml
//! [parameters]
//! sand_friction = 0.6      # μ of sand–sand and sand–rubber contacts (Table 1: 0.55, 0.52)
//! stiffness_scale = 1.5    # multiplies E* of every linear contact law
//! ```
//!
//! They are applied before the effects, so an effect that replaces a law (Hertz) is not scaled.

use super::{Effect, Model, Off};
use crate::physics::contact::{Normal, Tangential};

fn sand_friction(m: &mut Model, mu: f64) {
    let (sand, wall) = (m.sand, m.wall);
    // Sand against particles only: the walls stay frictionless (the shear box's convention).
    m.for_pairs(
        move |a, b| (a == sand || b == sand) && a != wall && b != wall,
        |l| {
            let Tangential::Coulomb { mu: m0, .. } = &mut l.tangential;
            *m0 = mu;
        },
    );
}

fn stiffness_scale(m: &mut Model, s: f64) {
    m.for_pairs(
        |_, _| true,
        |l| match &mut l.normal {
            Normal::Linear { e_star, .. } | Normal::Hertz { e_star, .. } => *e_star *= s,
            Normal::LinearFixed { kn } => *kn *= s,
        },
    );
}

/// Interparticle friction of sand.
pub const SAND_FRICTION: Effect = Effect {
    name: "sand_friction",
    parameter: "friction coefficient μ of sand–particle contacts",
    dim: None,
    range: (0.05, 1.5),
    default: 0.55,
    log_scale: false,
    // A parameter is never off; its Table 1 value stands in (a diagnosis only steps it).
    off: Off::At(0.55),
    physics: "src/physics/contact/mod.rs (Tangential::Coulomb)",
    summary: "μ of sand–sand and sand–rubber contacts (walls stay frictionless)",
    apply: sand_friction,
};

/// A common factor on the contact stiffnesses.
pub const STIFFNESS_SCALE: Effect = Effect {
    name: "stiffness_scale",
    parameter: "factor on E* (kn) of every contact law",
    dim: None,
    range: (0.1, 10.0),
    default: 1.0,
    log_scale: true,
    off: Off::At(1.0),
    physics: "src/physics/contact/normal_linear.rs",
    summary: "all contact stiffnesses times this factor",
    apply: stiffness_scale,
};

/// The re-tunable parameters.
pub const PARAMETERS: &[&Effect] = &[&SAND_FRICTION, &STIFFNESS_SCALE];

/// The stated plausible calibration range (1σ of the diagnosis' ridge prior) of a re-tunable
/// parameter at value `v`, in its units: sand friction ± 0.1 (Table 1's 0.55 is a typical
/// quartz-sand value; 0.45–0.65 spans the usual calibrations), stiffness ± 30 % of the value
/// (the spread of E* fits for the same material); any other parameter ± 20 % of its value.
/// The diagnosis uses it as the finite-difference step, so that the prior has scale 1.
pub fn prior_step(e: &Effect, v: f64) -> f64 {
    match e.name {
        "sand_friction" => 0.1,
        "stiffness_scale" => 0.3 * v,
        _ => 0.2 * v.abs(),
    }
}
