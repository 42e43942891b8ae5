//! Placing every body's member spheres from its pose: `x_s = X + q·l`, `v_s = V + ω × (q·l)`,
//! with `l` the member's offset in the body frame.
//!
//! Member after member that is a chain of some 45 multiplications and additions on three-vectors
//! (the rotation of `l` by the quaternion, then the moment arm's velocity), and on the paper
//! grains, 25 members or so a body, it was most of the integration. The members of one body share
//! its pose, so where the processor has AVX (detected at run time) their arithmetic is done
//! [`LANES`] members at a time, one lane each, written with the intrinsics (arrays of four left to
//! the compiler were split into SSE2 pairs and spilled to the stack: P's integration took 668–827
//! µs a step with them, against the 486–535 below).
//! Elsewhere the members are placed one by one. Each lane makes the scalar formula's IEEE
//! operations in the same order (nalgebra's `q * l`: `t = (u × l)·2`, `arm = (t·w + u × t) + l`,
//! with `u` and `w` the quaternion's vector and scalar parts; FMA is never enabled, so no
//! multiplication is fused with an addition), and the spheres are bit for
//! bit those of the scalar pass: a unit test pins it. On bench scenario P's consolidated
//! specimen (1 thread) the integration went from 759–772 to 486–535 µs a step, the step to 0.85 ×
//! (README, §Benchmark).

use super::state::{Bodies, Spheres};
use super::{grain, Quat, Vec3};
use rayon::prelude::*;

/// Members placed together, one lane each.
pub const LANES: usize = 4;

/// Places every sphere with its body (in parallel over runs of spheres; each sphere's position and
/// velocity depend on its body alone, so the result does not depend on the thread count).
pub fn place_all(bd: &Bodies, sp: &mut Spheres) {
    place_all_with(bd, sp, super::wide::avx());
}

fn place_all_with(bd: &Bodies, sp: &mut Spheres, wide: bool) {
    let (body, local) = (&sp.body, &sp.local);
    sp.pos
        .par_chunks_mut(grain::PLACE)
        .zip(sp.vel.par_chunks_mut(grain::PLACE))
        .enumerate()
        .for_each(|(c, (pos, vel))| {
            let s0 = c * grain::PLACE;
            let (body, local) = (&body[s0..], &local[s0..]);
            #[cfg(target_arch = "x86_64")]
            if wide {
                super::wide::assert_avx();
                // SAFETY: the processor has AVX, asserted just above.
                unsafe { place_chunk_avx(bd, body, local, s0, pos, vel) };
                return;
            }
            let _ = wide;
            place_chunk::<false>(bd, body, local, s0, pos, vel);
        });
}

/// [`place_chunk`] compiled for AVX, its groups of four members in AVX lanes.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn place_chunk_avx(
    bd: &Bodies,
    body: &[u32],
    local: &[Vec3],
    s0: usize,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
) {
    place_chunk::<true>(bd, body, local, s0, pos, vel);
}

/// The spheres `s0..s0 + pos.len()`, body run after body run (a body's members are consecutive:
/// [`Bodies::members`]); `body` and `local` start at sphere `s0`.
#[inline(always)]
fn place_chunk<const WIDE: bool>(
    bd: &Bodies,
    body: &[u32],
    local: &[Vec3],
    s0: usize,
    pos: &mut [Vec3],
    vel: &mut [Vec3],
) {
    let n = pos.len();
    let mut s = 0;
    while s < n {
        let b = body[s] as usize;
        let (first, count) = (bd.members[b].0 as usize, bd.members[b].1 as usize);
        if count == 1 {
            pos[s] = bd.pos[b];
            vel[s] = bd.vel[b];
            s += 1;
            continue;
        }
        // The body's members from this one on, within the chunk: the following spheres of its
        // `members` range that name it as their body (all of them in a consistent state; each
        // sphere is placed by the body it names, as sphere by sphere).
        let limit = if (first..first + count).contains(&(s0 + s)) {
            (first + count - s0).min(n)
        } else {
            s + 1
        };
        let end = s
            + 1
            + body[s + 1..limit]
                .iter()
                .take_while(|&&c| c as usize == b)
                .count();
        let (x, v, w, q) = (&bd.pos[b], &bd.vel[b], &bd.omega[b], &bd.ori[b]);
        place_run::<WIDE>(
            q,
            x,
            v,
            w,
            &local[s..end],
            &mut pos[s..end],
            &mut vel[s..end],
        );
        s = end;
    }
}

/// Member sphere at offset `l` of a body at `x` with orientation `q`, velocity `v` and angular
/// velocity `w`: its position and velocity.
#[inline(always)]
pub fn member(q: &Quat, x: &Vec3, v: &Vec3, w: &Vec3, l: &Vec3) -> (Vec3, Vec3) {
    let arm = q.transform_vector(l);
    (x + arm, v + w.cross(&arm))
}

/// Members of one body: with `WIDE`, [`LANES`] at a time in AVX lanes, the rest (all of them
/// without `WIDE`) one by one.
#[inline(always)]
fn place_run<const WIDE: bool>(
    q: &Quat,
    x: &Vec3,
    v: &Vec3,
    w: &Vec3,
    local: &[Vec3],
    pos: &mut [Vec3],
    vel: &mut [Vec3],
) {
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    #[cfg(target_arch = "x86_64")]
    let done = if WIDE { local.len() / LANES * LANES } else { 0 };
    #[cfg(target_arch = "x86_64")]
    if WIDE {
        for ((l, p), vv) in local[..done]
            .chunks_exact(LANES)
            .zip(pos[..done].chunks_exact_mut(LANES))
            .zip(vel[..done].chunks_exact_mut(LANES))
        {
            // SAFETY: `WIDE` is true only in `place_chunk_avx`, run only where the processor
            // has AVX.
            unsafe { four_avx(q, x, v, w, l, p, vv) };
        }
    }
    for ((l, p), vv) in local[done..]
        .iter()
        .zip(&mut pos[done..])
        .zip(&mut vel[done..])
    {
        (*p, *vv) = member(q, x, v, w, l);
    }
}

/// Four members of one body in AVX lanes, each lane [`member`]'s operations: the four members'
/// offsets are loaded into one register per coordinate ([`super::simd::ops::load4`]), and the
/// positions and velocities stored back the same way ([`super::simd::ops::store4`]).
///
/// # Safety
/// The processor must have AVX; `l`, `p` and `vv` must hold four vectors each.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn four_avx(
    q: &Quat,
    x: &Vec3,
    v: &Vec3,
    w: &Vec3,
    l: &[Vec3],
    p: &mut [Vec3],
    vv: &mut [Vec3],
) {
    use std::arch::x86_64::*;
    assert!(l.len() == LANES && p.len() == LANES && vv.len() == LANES);
    use super::simd::{
        ops::{load4, store4},
        V3,
    };
    let (u, qs) = (q.as_ref().vector(), q.as_ref().scalar());
    let (ux, uy, uz, qs) = (
        _mm256_set1_pd(u.x),
        _mm256_set1_pd(u.y),
        _mm256_set1_pd(u.z),
        _mm256_set1_pd(qs),
    );
    let two = _mm256_set1_pd(2.0);
    let (mul, sub, add) = (_mm256_mul_pd, _mm256_sub_pd, _mm256_add_pd);
    let V3 {
        x: lx,
        y: ly,
        z: lz,
    } = load4(l);
    // t = (u × l)·2
    let tx = mul(sub(mul(uy, lz), mul(uz, ly)), two);
    let ty = mul(sub(mul(uz, lx), mul(ux, lz)), two);
    let tz = mul(sub(mul(ux, ly), mul(uy, lx)), two);
    // arm = (t·w + u × t) + l
    let ax = add(add(mul(tx, qs), sub(mul(uy, tz), mul(uz, ty))), lx);
    let ay = add(add(mul(ty, qs), sub(mul(uz, tx), mul(ux, tz))), ly);
    let az = add(add(mul(tz, qs), sub(mul(ux, ty), mul(uy, tx))), lz);
    let b = _mm256_set1_pd;
    store4(
        p,
        V3 {
            x: add(b(x.x), ax),
            y: add(b(x.y), ay),
            z: add(b(x.z), az),
        },
    );
    let (wx, wy, wz) = (b(w.x), b(w.y), b(w.z));
    store4(
        vv,
        V3 {
            x: add(b(v.x), sub(mul(wy, az), mul(wz, ay))),
            y: add(b(v.y), sub(mul(wz, ax), mul(wx, az))),
            z: add(b(v.z), sub(mul(wx, ay), mul(wy, ax))),
        },
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn bits(v: &[Vec3]) -> Vec<[u64; 3]> {
        v.iter()
            .map(|a| [a.x.to_bits(), a.y.to_bits(), a.z.to_bits()])
            .collect()
    }

    /// Bodies of 1 to 30 members with random poses and offsets, placed one by one and (where
    /// the processor has AVX) in lanes, and by the scalar formula sphere by sphere: the same
    /// bits, on 1 and 2 threads.
    #[test]
    fn lanes_give_the_scalar_placement_bit_for_bit() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let mut bd = Bodies::default();
        let mut sp = Spheres::default();
        let mut r = |s: f64| {
            Vec3::new(
                rng.gen_range(-s..s),
                rng.gen_range(-s..s),
                rng.gen_range(-s..s),
            )
        };
        let mut sizes = Vec::new();
        for b in 0..400 {
            let n = [1, 1, 2, 3, 4, 5, 7, 8, 9, 25, 30][b % 11];
            sizes.push(n);
        }
        for (b, &n) in sizes.iter().enumerate() {
            let first = sp.body.len() as u32;
            bd.pos.push(r(0.05));
            bd.vel.push(r(1.0));
            bd.omega.push(r(100.0));
            let axis = nalgebra::Unit::new_normalize(r(1.0));
            bd.ori.push(Quat::from_axis_angle(&axis, r(3.0).x));
            bd.members.push((first, n));
            for _ in 0..n {
                sp.body.push(b as u32);
                sp.local.push(if n == 1 { Vec3::zeros() } else { r(1e-3) });
            }
        }
        let m = sp.body.len();
        // A state edited by hand: spheres inside clumps' member ranges naming other bodies (a
        // clump, a single sphere) are placed by the body they name, as sphere by sphere.
        let clump = |s: usize| bd.members[sp.body[s] as usize].1 > 1;
        let inside: Vec<usize> = (1..m - 1)
            .filter(|&s| clump(s) && sp.body[s - 1] == sp.body[s] && sp.body[s + 1] == sp.body[s])
            .step_by(97)
            .collect();
        assert!(inside.len() >= 3);
        for (k, &s) in inside.iter().enumerate() {
            sp.body[s] = if k % 2 == 0 { 9 } else { 0 };
        }
        let mut expect_p = vec![Vec3::zeros(); m];
        let mut expect_v = vec![Vec3::zeros(); m];
        for s in 0..m {
            let b = sp.body[s] as usize;
            if bd.members[b].1 == 1 {
                (expect_p[s], expect_v[s]) = (bd.pos[b], bd.vel[b]);
            } else {
                let arm = bd.ori[b].transform_vector(&sp.local[s]);
                expect_p[s] = bd.pos[b] + arm;
                expect_v[s] = bd.vel[b] + bd.omega[b].cross(&arm);
            }
        }
        for threads in [1, 2] {
            sp.pos = vec![Vec3::zeros(); m];
            sp.vel = vec![Vec3::zeros(); m];
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .unwrap();
            for wide in [false, crate::engine::wide::avx()] {
                sp.pos.fill(Vec3::zeros());
                sp.vel.fill(Vec3::zeros());
                pool.install(|| place_all_with(&bd, &mut sp, wide));
                let case = format!("{threads} thread(s), AVX lanes: {wide}");
                assert_eq!(bits(&sp.pos), bits(&expect_p), "positions, {case}");
                assert_eq!(bits(&sp.vel), bits(&expect_v), "velocities, {case}");
            }
        }
    }
}
