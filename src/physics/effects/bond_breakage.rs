//! Bond breakage of the rubber fibres (`src/physics/bond/parallel_bond.rs`): a bond breaks when
//! its largest normal stress `F̄n/A' + |M̄b|·R̄/I` exceeds the strength, or its shear stress
//! `|F̄s|/A' + |M̄t|·R̄/J` does. One parameter sets both (tensile strength = cohesion), so a fibre
//! pulled straight breaks at the load `σt·π·R̄²`.

use super::{Effect, Model, Off};

fn apply(m: &mut Model, strength: f64) {
    m.bond.tensile_strength = Some(strength);
    m.bond.cohesion = Some(strength);
}

pub const EFFECT: Effect = Effect {
    name: "bond_breakage",
    parameter: "bond strength σt (tensile = shear)",
    dim: Some(crate::units::Dim::Pressure),
    range: (1e3, 1e9),
    default: 1e6,
    log_scale: true,
    off: Off::Infinity,
    physics: "src/physics/bond/parallel_bond.rs",
    summary: "fibre bonds break above this stress (tensile and shear)",
    apply,
};
