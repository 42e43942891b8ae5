//! The DEM engine: state, neighbour search, contact bookkeeping, integration. It does no I/O.

pub mod clump;
