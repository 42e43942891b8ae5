//! Sand angularity: the grains as rigid clumps bubble-packed at smoothness angle `distance`
//! (`src/shape/bubble.rs`; more spheres and a closer fit to the grain's surface as it rises),
//! or, at 0, one sphere of equal volume per grain.

use super::{Effect, Model, Off};

fn apply(m: &mut Model, distance: f64) {
    m.grains.clumps = distance > 0.0;
    if distance > 0.0 {
        m.grains.distance = distance;
    }
}

pub const EFFECT: Effect = Effect {
    name: "sand_angularity",
    parameter: "bubble-packing distance, degrees (0 = spheres)",
    dim: None,
    range: (0.0, 170.0),
    default: 100.0,
    log_scale: false,
    // Off for a model of spheres (the variant it replaces); a clumps model's own distance is
    // not an off, so diagnose angularity against a spheres model.
    off: Off::Zero,
    physics: "src/shape/bubble.rs",
    summary: "grains as clumps at this resolution instead of equal-volume spheres",
    apply,
};
