//! Micro-scale descriptors computed from a world's state.

pub mod fibre;
pub mod fit;
