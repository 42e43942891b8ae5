//! Hertz–Mindlin contact (`src/physics/contact/normal_hertz.rs`) for sand–sand and sand–wall
//! contacts: `Fn = 4/3·E*·√R*·δ^(3/2)`, shear stiffness by Mindlin's ratio for ν = 0.25. The
//! parameter is the effective modulus `E*`; contacts with rubber keep the linear law.

use super::{Effect, Model, Off};
use crate::physics::contact::Normal;

/// Poisson's ratio of the sand (quartz ≈ 0.25).
pub const POISSON: f64 = 0.25;

fn apply(m: &mut Model, e_star: f64) {
    let (sand, wall) = (m.sand, m.wall);
    m.for_pairs(
        move |a, b| (a == sand && (b == sand || b == wall)) || (b == sand && a == wall),
        |l| {
            l.normal = Normal::Hertz {
                e_star,
                poisson: POISSON,
            }
        },
    );
}

pub const EFFECT: Effect = Effect {
    name: "hertz_mindlin",
    parameter: "effective modulus E* of sand contacts",
    dim: Some(crate::units::Dim::Pressure),
    range: (1e8, 1e11),
    default: 3e9,
    log_scale: true,
    off: Off::Replaces,
    physics: "src/physics/contact/normal_hertz.rs",
    summary: "non-linear Hertz normal force, Mindlin shear stiffness, on sand–sand and sand–wall",
    apply,
};
