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
pub mod lanes;
pub mod place;
pub mod reach;
#[cfg(target_arch = "x86_64")]
mod simd;
pub mod state;
pub mod timestep;
pub mod touched;
pub mod wall;
pub mod wide;
pub mod world;

/// Vector in SI units.
pub type Vec3 = nalgebra::Vector3<f64>;
/// Orientation of a body: rotates body (principal) axes into global axes.
pub type Quat = nalgebra::UnitQuaternion<f64>;

/// Smallest number of items a parallel task of the step takes (rayon `with_min_len`). Small
/// enough that the mini shear (~1,900 spheres and candidate pairs) splits over 2 threads (with
/// 1,024 its kernel was one task), large enough that a task outweighs its scheduling. Results
/// do not depend on it: every slot is written by one task and the sums gather in list order.
/// Measured with `sandrubber bench --baseline` (D on 2 threads: kernel 1.87×, step 1.10×).
/// Coarser grains for the cheap loops (placing 4,096, the rebuild test 8,192, so D runs both on
/// one thread) made D's 2-thread step slower, 0.86× (3 repetitions side by side): between two
/// parallel regions the idle thread goes to sleep, and the longer the serial stretch, the more
/// often the next region pays for waking it.
pub(crate) mod grain {
    /// Pair lists (sphere–sphere, sphere–wall, bonds) and per-sphere sums.
    pub const PAIRS: usize = 256;
    /// Per-body loops (force sums, integration).
    pub const BODIES: usize = 128;
    /// Placing member spheres (a few loads and stores each).
    pub const PLACE: usize = 512;
    /// The rebuild test (one distance per sphere).
    pub const REBUILD_TEST: usize = 1024;
}
