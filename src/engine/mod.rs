//! The DEM engine: state, neighbour search, contact bookkeeping, integration. It does no I/O.
//!
//! A step, in the order YADE's engine list runs it (so few-body cases agree with YADE to round-off):
//! reset forces → neighbour list (rebuilt only when a Verlet skin is used up) → contact geometry and
//! laws (sphere–sphere, sphere–wall) → servo walls read their force → gravity and local damping →
//! leapfrog integration of bodies and walls → clump members moved with their body.

pub mod clump;
pub mod contacts;
pub mod grid;
pub mod health;
pub mod integrate;
pub mod state;
pub mod wall;
pub mod world;

/// Vector in SI units.
pub type Vec3 = nalgebra::Vector3<f64>;
/// Orientation of a body: rotates body (principal) axes into global axes.
pub type Quat = nalgebra::UnitQuaternion<f64>;
