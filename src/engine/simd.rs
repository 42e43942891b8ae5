//! Three-vectors in AVX lanes: four vectors, one lane each, a register per coordinate, and the
//! lane-wise operations the engine's AVX loops ([`super::lanes`], [`super::place`],
//! [`super::integrate`], [`super::reach`]) are written with. Each operation is nalgebra's on
//! `Vector3<f64>` in every lane, IEEE operation for IEEE operation in the same order, so a loop
//! written with them gives the scalar loop's bits (FMA is never enabled, see [`super::wide`]).
//!
//! Written by hand with the intrinsics: no crate offers lanes of three-vectors whose
//! operations are pinned to nalgebra's order (arrays of four left to the compiler were split
//! into SSE2 pairs and spilled to the stack, see [`super::place`]).
#![cfg(target_arch = "x86_64")]

use super::Vec3;

// `load4` and `store4` read a `Vec3` as three consecutive f64.
const _: () = assert!(std::mem::size_of::<Vec3>() == 24 && std::mem::align_of::<Vec3>() == 8);

/// Three coordinates of four vectors, one register each.
#[derive(Clone, Copy)]
pub struct V3 {
    pub x: std::arch::x86_64::__m256d,
    pub y: std::arch::x86_64::__m256d,
    pub z: std::arch::x86_64::__m256d,
}

pub mod ops {
    //! Lane-wise operations on [`V3`], each nalgebra's on `Vector3<f64>` in every lane.
    use super::V3;
    use std::arch::x86_64::*;

    #[inline(always)]
    pub unsafe fn add(a: V3, b: V3) -> V3 {
        V3 {
            x: _mm256_add_pd(a.x, b.x),
            y: _mm256_add_pd(a.y, b.y),
            z: _mm256_add_pd(a.z, b.z),
        }
    }
    #[inline(always)]
    pub unsafe fn sub(a: V3, b: V3) -> V3 {
        V3 {
            x: _mm256_sub_pd(a.x, b.x),
            y: _mm256_sub_pd(a.y, b.y),
            z: _mm256_sub_pd(a.z, b.z),
        }
    }
    /// `a * s`, component by component.
    #[inline(always)]
    pub unsafe fn scale(a: V3, s: __m256d) -> V3 {
        V3 {
            x: _mm256_mul_pd(a.x, s),
            y: _mm256_mul_pd(a.y, s),
            z: _mm256_mul_pd(a.z, s),
        }
    }
    /// `a ∘ b`, component by component (nalgebra's `component_mul`).
    #[inline(always)]
    pub unsafe fn comp_mul(a: V3, b: V3) -> V3 {
        V3 {
            x: _mm256_mul_pd(a.x, b.x),
            y: _mm256_mul_pd(a.y, b.y),
            z: _mm256_mul_pd(a.z, b.z),
        }
    }
    /// `a / b`, component by component (nalgebra's `component_div`).
    #[inline(always)]
    pub unsafe fn comp_div(a: V3, b: V3) -> V3 {
        V3 {
            x: _mm256_div_pd(a.x, b.x),
            y: _mm256_div_pd(a.y, b.y),
            z: _mm256_div_pd(a.z, b.z),
        }
    }
    /// `a / s`, component by component.
    #[inline(always)]
    pub unsafe fn div(a: V3, s: __m256d) -> V3 {
        V3 {
            x: _mm256_div_pd(a.x, s),
            y: _mm256_div_pd(a.y, s),
            z: _mm256_div_pd(a.z, s),
        }
    }
    #[inline(always)]
    pub unsafe fn dot(a: V3, b: V3) -> __m256d {
        _mm256_add_pd(
            _mm256_add_pd(_mm256_mul_pd(a.x, b.x), _mm256_mul_pd(a.y, b.y)),
            _mm256_mul_pd(a.z, b.z),
        )
    }
    #[inline(always)]
    pub unsafe fn cross(a: V3, b: V3) -> V3 {
        V3 {
            x: _mm256_sub_pd(_mm256_mul_pd(a.y, b.z), _mm256_mul_pd(a.z, b.y)),
            y: _mm256_sub_pd(_mm256_mul_pd(a.z, b.x), _mm256_mul_pd(a.x, b.z)),
            z: _mm256_sub_pd(_mm256_mul_pd(a.x, b.y), _mm256_mul_pd(a.y, b.x)),
        }
    }
    /// `-a`: the sign bits flipped, as the scalar negation does.
    #[inline(always)]
    pub unsafe fn neg(a: V3) -> V3 {
        let m = _mm256_set1_pd(-0.0);
        V3 {
            x: _mm256_xor_pd(a.x, m),
            y: _mm256_xor_pd(a.y, m),
            z: _mm256_xor_pd(a.z, m),
        }
    }
    /// `b` where `mask` has its bits set, else `a`.
    #[inline(always)]
    pub unsafe fn pick(a: V3, b: V3, mask: __m256d) -> V3 {
        V3 {
            x: _mm256_blendv_pd(a.x, b.x, mask),
            y: _mm256_blendv_pd(a.y, b.y, mask),
            z: _mm256_blendv_pd(a.z, b.z, mask),
        }
    }
    #[inline(always)]
    pub unsafe fn splat(v: f64) -> V3 {
        let s = _mm256_set1_pd(v);
        V3 { x: s, y: s, z: s }
    }
    /// `v[at[0]] … v[at[3]]`, one lane each.
    #[inline(always)]
    pub unsafe fn gather(v: &[crate::engine::Vec3], at: &[usize; 4]) -> V3 {
        let (a, b, c, d) = (&v[at[0]], &v[at[1]], &v[at[2]], &v[at[3]]);
        V3 {
            x: _mm256_set_pd(d.x, c.x, b.x, a.x),
            y: _mm256_set_pd(d.y, c.y, b.y, a.y),
            z: _mm256_set_pd(d.z, c.z, b.z, a.z),
        }
    }
    /// `v[at[0]] … v[at[3]]`, one lane each.
    #[inline(always)]
    pub unsafe fn gather1(v: &[f64], at: &[usize; 4]) -> __m256d {
        _mm256_set_pd(v[at[3]], v[at[2]], v[at[1]], v[at[0]])
    }
    /// Rows into columns: `r[l][c]` becomes lane `l` of the result's `c`-th register.
    #[inline(always)]
    pub unsafe fn transpose(r: [__m256d; 4]) -> [__m256d; 4] {
        let t0 = _mm256_unpacklo_pd(r[0], r[1]); // r0a r1a | r0c r1c
        let t1 = _mm256_unpackhi_pd(r[0], r[1]); // r0b r1b | r0d r1d
        let t2 = _mm256_unpacklo_pd(r[2], r[3]); // r2a r3a | r2c r3c
        let t3 = _mm256_unpackhi_pd(r[2], r[3]); // r2b r3b | r2d r3d
        [
            _mm256_permute2f128_pd::<0x20>(t0, t2),
            _mm256_permute2f128_pd::<0x20>(t1, t3),
            _mm256_permute2f128_pd::<0x31>(t0, t2),
            _mm256_permute2f128_pd::<0x31>(t1, t3),
        ]
    }
    /// Four consecutive vectors (twelve consecutive f64, as `Vec3` stores its coordinates),
    /// one lane each: `[x0 y0 z0 x1] [y1 z1 x2 y2] [z2 x3 y3 z3]` loaded and shuffled into
    /// `[x0 x1 x2 x3] [y0 y1 y2 y3] [z0 z1 z2 z3]` (six shuffles).
    #[inline(always)]
    pub unsafe fn load4(v: &[crate::engine::Vec3]) -> V3 {
        assert!(v.len() >= 4);
        let at = v.as_ptr().cast::<f64>();
        let (a, b, c) = (
            _mm256_loadu_pd(at),
            _mm256_loadu_pd(at.add(4)),
            _mm256_loadu_pd(at.add(8)),
        );
        let xy = _mm256_permute2f128_pd::<0x30>(a, b); // x0 y0 | x2 y2
        let zx = _mm256_permute2f128_pd::<0x21>(a, c); // z0 x1 | z2 x3
        let yz = _mm256_permute2f128_pd::<0x30>(b, c); // y1 z1 | y3 z3
        V3 {
            x: _mm256_shuffle_pd::<0b1010>(xy, zx),
            y: _mm256_shuffle_pd::<0b0101>(xy, yz),
            z: _mm256_shuffle_pd::<0b1010>(zx, yz),
        }
    }
    /// [`load4`] the other way: lane `l` into `v[l]` (seven shuffles).
    #[inline(always)]
    pub unsafe fn store4(v: &mut [crate::engine::Vec3], a: V3) {
        assert!(v.len() >= 4);
        let at = v.as_mut_ptr().cast::<f64>();
        let xy = _mm256_unpacklo_pd(a.x, a.y); // x0 y0 | x2 y2
        let t = _mm256_unpackhi_pd(a.x, a.y); // x1 y1 | x3 y3
        let zx = _mm256_shuffle_pd::<0b0000>(a.z, t); // z0 x1 | z2 x3
        let yz = _mm256_shuffle_pd::<0b1111>(t, a.z); // y1 z1 | y3 z3
        _mm256_storeu_pd(at, _mm256_permute2f128_pd::<0x20>(xy, zx));
        _mm256_storeu_pd(at.add(4), _mm256_permute2f128_pd::<0x30>(yz, xy));
        _mm256_storeu_pd(at.add(8), _mm256_permute2f128_pd::<0x31>(zx, yz));
    }
}
