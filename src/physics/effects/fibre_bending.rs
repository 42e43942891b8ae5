//! Fibre bending stiffness: the radius multiplier λ̄ of the fibres' parallel bonds
//! (`src/physics/bond/parallel_bond.rs`). The bond radius `R̄ = λ̄·r` scales the axial stiffness
//! by λ̄² and the bending and twisting stiffness by λ̄⁴.

use super::{Effect, Model, Off};

fn apply(m: &mut Model, lambda: f64) {
    m.bond.radius_multiplier = lambda;
}

pub const EFFECT: Effect = Effect {
    name: "fibre_bending",
    parameter: "bond radius multiplier λ̄",
    dim: None,
    range: (0.2, 3.0),
    default: 1.0,
    log_scale: true,
    off: Off::At(1.0),
    physics: "src/physics/bond/parallel_bond.rs",
    summary: "fibre bonds of radius λ̄·r: bending stiffness ∝ λ̄⁴",
    apply,
};
