//! The hot loops compiled twice: once for the x86-64 baseline (SSE2) and once for AVX, the copy
//! chosen at run time where the processor has AVX ([`avx`]).
//!
//! Why: the baseline's two-operand SSE2 instructions overwrite one of their operands, so the
//! compiled contact kernel spends a large part of its instructions copying registers and
//! spilling them to the stack (perf annotate on bench scenario A put four of its ten hottest
//! instructions on register copies, `movapd`, and two on reloads from the stack). AVX's
//! three-operand (VEX) forms of the same operations need none of those copies, and the compiler
//! may use its four-wide registers where it vectorises. Measured side by side with the build
//! before on A, 1 thread: kernel floor 1.086 ×, full step 1.052 × (medians of 7; README,
//! §Benchmark).
//! A build for the processor it runs on (`-C target-cpu=native`) would compile the whole binary
//! so, but it stops with an illegal instruction on a processor without AVX; the copies here are
//! picked per processor.
//!
//! Same results bit for bit: AVX's additions, multiplications, divisions and square roots are
//! the IEEE operations SSE2's are, rounded the same way, and the compiler keeps the source's
//! order of operations (it reassociates no floating-point arithmetic). FMA, the one extension
//! that would change results (a multiplication and an addition rounded once), is never enabled.
//! The snapshots and cross-checks pin it, and the copies are compared with each other through
//! [`baseline`]: the kernels' in the deposition tests (spheres, clumps, fibres) and the shear
//! test (plain law and rolling resistance), the integration's and the bound's in their unit
//! tests.

use std::cell::Cell;

thread_local! {
    /// Set by [`baseline`] on this thread.
    static BASELINE: Cell<bool> = const { Cell::new(false) };
}

/// Whether the hot loops started from this thread run their AVX copies: the processor has AVX
/// (detected once and cached by the standard library) and the thread is not inside
/// [`baseline`].
#[inline]
pub fn avx() -> bool {
    processor_has_avx() && !BASELINE.with(Cell::get)
}

/// Panics unless this processor has AVX: called where an AVX copy starts (on any thread), so
/// that calling it is sound whatever its caller asked for.
#[inline]
pub fn assert_avx() {
    assert!(
        processor_has_avx(),
        "an AVX copy of a hot loop on a processor without AVX"
    );
}

/// Whether this processor has AVX.
#[inline]
fn processor_has_avx() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Runs `f` with the copies of the hot loops for any processor, as on a processor without AVX:
/// for the tests that compare the two copies' results bit for bit. The choice is made where a
/// stage starts (the kernels, the integration, the placing), on the thread that steps the world,
/// so `f` must step it on this thread (inside `ThreadPool::install`, call this inside too).
pub fn baseline<R>(f: impl FnOnce() -> R) -> R {
    struct Restore(bool);
    impl Drop for Restore {
        fn drop(&mut self) {
            BASELINE.with(|b| b.set(self.0));
        }
    }
    let _restore = Restore(BASELINE.with(|b| b.replace(true)));
    f()
}
