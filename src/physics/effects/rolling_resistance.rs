//! Rolling resistance (PFC rrlinear, `src/physics/contact/rolling_rrlinear.rs`) on every contact
//! involving sand: a couple `|M| ≤ μr·R̄·Fn` resisting relative rolling.

use super::{Effect, Model, Off};
use crate::physics::contact::Rolling;

fn apply(m: &mut Model, mu_r: f64) {
    let which = m.sand_pairs();
    m.for_pairs(which, |l| l.rolling = Some(Rolling::Rrlinear { mu_r }));
}

pub const EFFECT: Effect = Effect {
    name: "rolling_resistance",
    parameter: "rolling friction μr",
    dim: None,
    range: (0.0, 1.0),
    default: 0.05,
    log_scale: false,
    off: Off::Zero,
    physics: "src/physics/contact/rolling_rrlinear.rs",
    summary: "rrlinear couple on sand contacts, kr = ks·R̄², |M| ≤ μr·R̄·Fn",
    apply,
};
