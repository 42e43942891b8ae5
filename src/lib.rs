//! sandrubber — discrete-element modelling of sand–rubber mixtures.
//!
//! Layout (dependencies point one way: cli → scenario/harness/analysis → io → engine/physics):
//! - [`engine`]: bodies, walls, neighbour search, contact bookkeeping, integration. No I/O.
//! - [`physics`]: the force laws, one physical effect per file.
//! - [`io`]: scenario files (TOML, units converted to SI at the edge), CSV, VTK, plots.
//! - [`scenario`]: ready-made test set-ups (a registry).
//! - [`harness`]: export of states and cross-checks against YADE and LIGGGHTS.
//! - [`parallel`]: where run loops execute (pool threads, independent runs side by side).
//! - [`shape`]: sand grain shapes (STL or procedural), shape statistics, bubble packing into
//!   clump templates.

pub mod analysis;
pub mod bench;
pub mod driver;
pub mod engine;
pub mod harness;
pub mod io;
pub mod parallel;
pub mod physics;
pub mod scenario;
pub mod shape;
pub mod units;
