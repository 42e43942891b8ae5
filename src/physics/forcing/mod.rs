//! Body forces and force modifiers applied after all contact forces are summed.

pub mod damping_local;
pub mod gravity;
