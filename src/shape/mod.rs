//! Sand grain shapes: surface meshes (STL or procedural), their shape statistics, and bubble
//! packing into clumps of overlapping spheres, collected into a cached template library.
//!
//! - [`mesh`]: the triangle surface and its validity checks;
//! - [`stl`]: reading ASCII/binary STL (with a `scale` in metres per file unit, default mm),
//!   writing binary STL;
//! - [`procedural`]: irregular sand-like grains from spherical harmonics;
//! - [`stats`]: volume, area, equivalent diameter, principal axes, aspect ratios, sphericity,
//!   convexity;
//! - [`bubble`]: bubble packing with PFC's `ratio` and `distance`;
//! - [`library`]: templates (dimensionless clumps) for a set of shapes, packed in parallel and
//!   cached on disk;
//! - [`command`]: the `shapes` subcommand's outputs (table, VTK, histogram).
//!
//! Lengths are metres, except inside a [`library::Template`], which is dimensionless.

pub mod bubble;
pub mod command;
pub mod error;
pub mod library;
pub mod mesh;
pub mod procedural;
pub mod stats;
pub mod stl;

pub use error::ShapeError;
pub use library::{library, ShapeSource, Template};
pub use mesh::Mesh;
pub use stats::ShapeStats;
