//! Micro-scale descriptors computed from a world's state, and features of measured curves.

pub mod curve;
pub mod diagnose;
pub mod fabric;
pub mod fibre;
pub mod fit;
pub mod lab;
