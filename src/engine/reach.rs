//! How far the spheres have moved since the lists were built, bounded body by body.
//!
//! The Verlet and near lists stay valid while no sphere has moved more than part of their
//! margin since their build. The exact test takes one distance per sphere
//! ([`super::world::World::update_lists`]), a pass over every sphere's three positions (now, at
//! the Verlet build, at the near build) each step. A rigid body's members move with it: a
//! member at arm `l` from the centre of mass has moved by `ΔX + (R(q) − R(q₀))·l`, at most
//! `|ΔX| + 2|sin(θ/2)|·|l|` for a rotation θ since the build, and `|sin(θ/2)|` is the norm of
//! the imaginary part of `q·q₀⁻¹`. One bound per body covers all its members: on the paper
//! grains (~25 spheres each, 4,264 bodies for 56,246 spheres on bench scenario P) one
//! evaluation per 13 spheres.
//!
//! The bound only ever says "nothing needs building"; whenever it does not, the exact test
//! decides. Every build therefore happens at the step the exact test alone would make it, and
//! the run (lists, builds, the adaptive time step fed by them, every result) is bit for bit the
//! run without the bound. That needs the bound to be at least every distance the exact test
//! computes, rounding included:
//! - it is taken right after the members were placed from their bodies' poses
//!   ([`super::world::World::integrate`]), so the spheres are where the poses put them;
//! - at a build, each body records how far its members' build positions lie from where its
//!   recorded pose places them (`off`; 0 unless a pose was changed by hand without placing its
//!   members, in which case the bound grows by it);
//! - positions are `X + q·l` in floating point, rounded by a few units of the last place of
//!   `|X| + |l|` at either time; the bound adds 10⁻¹³ of that and 10⁻¹² of itself, more than a
//!   thousand times those roundings, and ~10⁻¹⁰ of the margins they are compared with on the
//!   presets (skins of micrometres to millimetres in boxes of centimetres).

use super::state::Bodies;
use super::{grain, Quat, Vec3};
use rayon::prelude::*;

/// Relative and absolute (per metre of `|X| + |l|`) allowance for the rounding of the
/// positions and of the bound itself; see the module documentation for their size.
const RELATIVE: f64 = 1e-12;
const ABSOLUTE: f64 = 1e-13;

/// The bodies' poses at a build of the lists (workspace of the world, not saved).
#[derive(Debug, Clone, Default)]
pub struct Snapshot {
    pos: Vec<Vec3>,
    ori: Vec<Quat>,
    /// Largest arm `|l|` of the body's members.
    arm: Vec<f64>,
    /// Largest distance of a member's position at the build from where the recorded pose
    /// places it (0 when the members were placed from the poses).
    off: Vec<f64>,
    /// Spheres at the build.
    spheres: usize,
    /// The largest `|X| + |l|` of a body at the build (the scale of the positions' rounding).
    reach: f64,
}

impl Snapshot {
    /// Records the bodies' poses beside the sphere positions `pos` of a build.
    pub fn take(&mut self, b: &Bodies, pos: &[Vec3], local: &[Vec3]) {
        self.pos.clone_from(&b.pos);
        self.ori.clone_from(&b.ori);
        self.spheres = pos.len();
        let n = b.len();
        self.arm.resize(n, 0.0);
        self.off.resize(n, 0.0);
        self.arm
            .par_iter_mut()
            .zip(self.off.par_iter_mut())
            .enumerate()
            .with_min_len(grain::BODIES)
            .for_each(|(k, (arm, off))| {
                let (first, m) = b.members[k];
                let (x, q) = (b.pos[k], b.ori[k]);
                let (mut a, mut o) = (0.0f64, 0.0f64);
                for s in first as usize..(first + m) as usize {
                    // Where World::place_members puts the member.
                    let placed = if m == 1 {
                        x
                    } else {
                        x + q.transform_vector(&local[s])
                    };
                    a = a.max(local[s].norm());
                    o = o.max((pos[s] - placed).norm());
                }
                (*arm, *off) = (if m == 1 { 0.0 } else { a }, o);
            });
        self.reach = (self.pos.iter().zip(&self.arm))
            .map(|(x, a)| x.norm() + a)
            .fold(0.0, f64::max);
    }

    /// Heap bytes of its arrays.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.pos[..])
            + size_of_val(&self.ori[..])
            + size_of_val(&self.arm[..])
            + size_of_val(&self.off[..])
    }

    /// True when the snapshot describes these bodies and spheres.
    fn fits(&self, b: &Bodies, spheres: usize) -> bool {
        self.spheres == spheres && self.pos.len() == b.len()
    }
}

/// The largest move of any member since each of two snapshots, bounded from the bodies' poses
/// (`None` if either snapshot does not describe the current bodies).
pub fn bound(b: &Bodies, spheres: usize, verlet: &Snapshot, near: &Snapshot) -> Option<(f64, f64)> {
    if !verlet.fits(b, spheres) || !near.fits(b, spheres) {
        return None;
    }
    // Chunks of bodies, each chunk's largest moves in one loop (compiled for AVX where the
    // processor has it, see `super::wide`). The maximum of non-negative numbers does not depend
    // on the order it is taken in, so neither does the bound on the chunks or the thread count.
    let wide = super::wide::avx();
    let (v, n) = (0..b.len().div_ceil(CHUNK))
        .into_par_iter()
        .map(|c| {
            let range = c * CHUNK..((c + 1) * CHUNK).min(b.len());
            #[cfg(target_arch = "x86_64")]
            if wide {
                super::wide::assert_avx();
                // SAFETY: the processor has AVX, asserted just above.
                return unsafe { largest_avx(b, verlet, near, range) };
            }
            let _ = wide;
            largest(b, verlet, near, range)
        })
        .reduce(
            || ((0.0, 0.0), (0.0, 0.0)),
            |a, c| (most(a.0, c.0), most(a.1, c.1)),
        );
    // The rounding allowance of every body at once: at most `|X| + |l| ≤ reach + move`.
    let total = |s: &Snapshot, (d2, m): (f64, f64)| {
        let m = d2.sqrt().max(m);
        m * (1.0 + RELATIVE + ABSOLUTE) + ABSOLUTE * s.reach
    };
    Some((total(verlet, v), total(near, n)))
}

/// Bodies a parallel task of [`bound`] takes (the grain of the per-body loops, as before the
/// chunks: coarser grains for the cheap loops made the mini shear slower on 2 threads, see
/// [`grain`]).
const CHUNK: usize = grain::BODIES;

/// The larger of two (squared move of a single sphere, move of a clump's members) pairs.
#[inline(always)]
fn most(a: (f64, f64), c: (f64, f64)) -> (f64, f64) {
    (a.0.max(c.0), a.1.max(c.1))
}

/// Body `k`'s move since snapshot `s`: the square of its move if it has one sphere at its
/// centre (a square root for the largest only), else its members' largest move. The turn's
/// `|sin(θ/2)|`, the norm of the imaginary part of `Δq = q·q₀⁻¹`, is at most `|Δq − 1| = |q −
/// q₀|`, and at most `|q + q₀|` (the same rotation through −q₀): four differences instead of a
/// product.
#[inline(always)]
fn one(b: &Bodies, s: &Snapshot, k: usize) -> (f64, f64) {
    let d2 = (b.pos[k] - s.pos[k]).norm_squared();
    let (arm, off) = (s.arm[k], s.off[k]);
    if arm == 0.0 && off == 0.0 {
        return (d2, 0.0);
    }
    let (q, q0) = (b.ori[k].coords, s.ori[k].coords);
    let turn = (q - q0).norm_squared().min((q + q0).norm_squared()).sqrt();
    (0.0, d2.sqrt() + 2.0 * turn * arm + off)
}

/// The largest moves of bodies `range` since the two snapshots.
#[inline(always)]
fn largest(
    b: &Bodies,
    verlet: &Snapshot,
    near: &Snapshot,
    range: std::ops::Range<usize>,
) -> ((f64, f64), (f64, f64)) {
    let mut acc = ((0.0, 0.0), (0.0, 0.0));
    for k in range {
        acc = (most(acc.0, one(b, verlet, k)), most(acc.1, one(b, near, k)));
    }
    acc
}

/// [`largest`] compiled for AVX, four bodies at a time where all four are single spheres
/// placed from their poses in both snapshots (`arm` and `off` zero: [`one`]'s first case),
/// their squared moves in lanes (`|d|² = d·d`, nalgebra's order) and each snapshot's largest
/// kept per lane by `max_pd`, which like `f64::max` keeps the running maximum where the move is
/// NaN. The maximum of non-negative numbers is the same in any order, so the bound is
/// [`largest`]'s to the bit (a unit test compares them).
///
/// Why: the scalar loop, one body at a time with `f64::max`'s NaN test, was 3.5 % of bench
/// scenario A's samples under perf, for a pass that reads 104 B a body.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn largest_avx(
    b: &Bodies,
    verlet: &Snapshot,
    near: &Snapshot,
    range: std::ops::Range<usize>,
) -> ((f64, f64), (f64, f64)) {
    use super::simd::ops::{dot, load4, sub};
    use std::arch::x86_64::*;
    const LANES: usize = 4;
    let points = |s: &Snapshot, k: usize| {
        let zero = |a: &[f64]| a[k..k + LANES].iter().all(|&x| x == 0.0);
        zero(&s.arm) && zero(&s.off)
    };
    let mut acc = ((0.0, 0.0), (0.0, 0.0));
    let (mut v, mut n) = (_mm256_setzero_pd(), _mm256_setzero_pd());
    let mut k = range.start;
    while k < range.end {
        if k + LANES <= range.end && points(verlet, k) && points(near, k) {
            let r = k..k + LANES;
            // SAFETY: this function runs only where the processor has AVX; `load4` reads the
            // four vectors of each slice.
            unsafe {
                let x = load4(&b.pos[r.clone()]);
                let dv = sub(x, load4(&verlet.pos[r.clone()]));
                let dn = sub(x, load4(&near.pos[r]));
                v = _mm256_max_pd(dot(dv, dv), v);
                n = _mm256_max_pd(dot(dn, dn), n);
            }
            k += LANES;
        } else {
            acc = (most(acc.0, one(b, verlet, k)), most(acc.1, one(b, near, k)));
            k += 1;
        }
    }
    let (mut lv, mut ln) = ([0.0; LANES], [0.0; LANES]);
    // SAFETY: four f64 written into arrays of four.
    unsafe {
        _mm256_storeu_pd(lv.as_mut_ptr(), v);
        _mm256_storeu_pd(ln.as_mut_ptr(), n);
    }
    for l in 0..LANES {
        acc = (most(acc.0, (lv[l], 0.0)), most(acc.1, (ln[l], 0.0)));
    }
    acc
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::clump::{self, InertiaRule};
    use crate::engine::state::{BodySpec, State};
    use rand::{Rng, SeedableRng};

    /// Adds a body at rest of spheres of radius 0.2 mm at `at + c` for each `c` of `members`.
    fn add_body(st: &mut State, at: Vec3, members: impl Iterator<Item = Vec3>) {
        let spec = BodySpec {
            spheres: members.map(|c| (at + c, 2e-4)).collect(),
            material: 0,
            velocity: Vec3::zeros(),
            omega: Vec3::zeros(),
            blocked: 0,
        };
        let p = clump::mass_properties(&spec.spheres, 2650.0, InertiaRule::SumOfMembers);
        st.add_body(&spec, &p);
    }

    /// A clump of 9 spheres far from the origin (so the positions' rounding is that of a box
    /// of centimetres), a single sphere, and a clump of 2.
    fn state() -> State {
        let mut st = State::default();
        let at = Vec3::new(0.031, -0.017, 0.012);
        let mut add = |members: Vec<Vec3>| add_body(&mut st, at, members.into_iter());
        add((0..9)
            .map(|k| Vec3::new(1e-4 * k as f64, 3e-5 * (k * k) as f64, -2e-5 * k as f64))
            .collect());
        add(vec![Vec3::new(1e-3, 1e-3, 0.0)]);
        add(vec![Vec3::new(0.0, 2e-3, 0.0), Vec3::new(3e-4, 2e-3, 1e-4)]);
        st
    }

    /// The most the bound may exceed a move `exact` of these bodies by: its allowance at `exact`
    /// (the reach of the bodies is below 0.05 m), and 10⁻¹⁶ m for the rounding of the placed
    /// positions, a few units of the last place of ~0.04 m (7·10⁻¹⁸ m each).
    fn allowance(exact: f64) -> f64 {
        exact * (RELATIVE + ABSOLUTE) + ABSOLUTE * 0.05 + 1e-16
    }

    fn largest_move(a: &[Vec3], b: &[Vec3]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(p, q)| (p - q).norm())
            .fold(0.0, f64::max)
    }

    /// After random moves and turns, large and down to a few units of the last place, the
    /// bound is never below the largest move the exact test computes from the placed spheres,
    /// and for moves without turns it is that move to within its allowance. Fails if the turn
    /// term is left out (or halved), or the rounding allowance dropped: the 10⁻¹⁸ m moves then
    /// come out below the exact test's. Both copies of the loop (for AVX and for any
    /// processor) give the same bits.
    #[test]
    fn the_bound_covers_every_members_move_rounding_included() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        for trial in 0..2000 {
            let mut st = state();
            let (n, at_build) = (st.spheres.len(), st.spheres.pos.clone());
            let mut snap = Snapshot::default();
            snap.take(&st.bodies, &at_build, &st.spheres.local);
            snap.off.iter().for_each(|&o| assert_eq!(o, 0.0));
            let scale = 10f64.powf(rng.gen_range(-18.0..-4.0));
            let turns = trial % 2 == 0;
            for b in 0..st.bodies.len() {
                let d = Vec3::new(rng.gen(), rng.gen(), rng.gen()) - Vec3::repeat(0.5);
                st.bodies.pos[b] += d * scale;
                if turns {
                    let axis = Vec3::new(rng.gen(), rng.gen(), rng.gen()) - Vec3::repeat(0.5);
                    let q = Quat::from_scaled_axis(axis * scale * 1e3);
                    st.bodies.ori[b] = q * st.bodies.ori[b];
                }
            }
            st.update_all_members();
            let exact = largest_move(&st.spheres.pos, &at_build);
            let (v, near) = bound(&st.bodies, n, &snap, &snap).expect("snapshots fit");
            assert_eq!(v, near);
            // The loop compiled for any processor gives the AVX copy's bits.
            let (v0, _) = crate::engine::wide::baseline(|| bound(&st.bodies, n, &snap, &snap))
                .expect("snapshots fit");
            assert_eq!(
                v0.to_bits(),
                v.to_bits(),
                "trial {trial}: the two copies differ"
            );
            assert!(
                v >= exact,
                "trial {trial}: bound {v:e} below the move {exact:e}"
            );
            if !turns {
                assert!(v <= exact + allowance(exact), "{v:e} against {exact:e}");
            }
        }
    }

    /// Many bodies, most of them single spheres (the AVX lanes' case, four in a row) and every
    /// seventh a clump of three, with two snapshots taken at different times: the AVX copy of
    /// the bound gives the scalar copy's bits, the largest move in a lane, in a clump and in
    /// the part group at a chunk's end alike, and with a NaN position among the lanes; and it
    /// covers the exact move.
    #[test]
    fn the_lanes_give_the_scalar_bound_bit_for_bit() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let mut st = State::default();
        let n_bodies = CHUNK + 75;
        for b in 0..n_bodies {
            let at = Vec3::new(rng.gen(), rng.gen(), rng.gen()) * 0.05;
            let members = if b % 7 == 3 { 3 } else { 1 };
            let offsets = (0..members).map(|m| Vec3::new(3e-4 * m as f64, 0.0, 1e-4 * m as f64));
            add_body(&mut st, at, offsets);
        }
        let n = st.spheres.len();
        let shake = |st: &mut State, rng: &mut rand_pcg::Pcg64, scale: f64| {
            for b in 0..st.bodies.len() {
                let d = Vec3::new(rng.gen(), rng.gen(), rng.gen()) - Vec3::repeat(0.5);
                st.bodies.pos[b] += d * scale;
                let axis = Vec3::new(rng.gen(), rng.gen(), rng.gen()) - Vec3::repeat(0.5);
                st.bodies.ori[b] = Quat::from_scaled_axis(axis * scale * 1e2) * st.bodies.ori[b];
            }
            st.update_all_members();
        };
        let (mut verlet, mut near) = (Snapshot::default(), Snapshot::default());
        verlet.take(&st.bodies, &st.spheres.pos, &st.spheres.local);
        shake(&mut st, &mut rng, 1e-6);
        near.take(&st.bodies, &st.spheres.pos, &st.spheres.local);
        shake(&mut st, &mut rng, 1e-6);
        let bits = |(a, b): (f64, f64)| (a.to_bits(), b.to_bits());
        let both = |st: &State| {
            let wide = bound(&st.bodies, n, &verlet, &near).expect("snapshots fit");
            let scalar = crate::engine::wide::baseline(|| bound(&st.bodies, n, &verlet, &near))
                .expect("snapshots fit");
            (wide, scalar)
        };
        // The largest move in each body in turn: every lane, the clumps, the part groups.
        for big in 0..n_bodies {
            let mut moved = st.clone();
            moved.bodies.pos[big].x += 1e-4;
            moved.update_all_members();
            let (wide, scalar) = both(&moved);
            assert_eq!(
                bits(wide),
                bits(scalar),
                "largest move in body {big}: copies differ"
            );
            // Every member's move since the Verlet snapshot, against the bodies' poses there.
            let exact = (0..n)
                .map(|s| {
                    let b = moved.spheres.body[s] as usize;
                    let l = moved.spheres.local[s];
                    let then = if moved.bodies.members[b].1 == 1 {
                        verlet.pos[b]
                    } else {
                        verlet.pos[b] + verlet.ori[b].transform_vector(&l)
                    };
                    (moved.spheres.pos[s] - then).norm()
                })
                .fold(0.0, f64::max);
            assert!(wide.0 >= exact, "body {big}: {:e} below {exact:e}", wide.0);
        }
        // A NaN position before and after the largest move, in every lane: the copies agree.
        for bad in (0..n_bodies).step_by(3) {
            for big in (0..n_bodies).step_by(5) {
                let mut moved = st.clone();
                moved.bodies.pos[big].x += 1e-4;
                moved.bodies.pos[bad].y = f64::NAN;
                let (wide, scalar) = both(&moved);
                assert_eq!(bits(wide), bits(scalar), "NaN in {bad}, move in {big}");
            }
        }
    }

    /// A pose changed without placing the members at a build is counted (`off`), and a
    /// snapshot of other bodies or spheres gives no bound.
    #[test]
    fn members_away_from_their_pose_at_the_build_are_counted() {
        let mut st = state();
        st.bodies.pos[0] += Vec3::new(2e-5, 0.0, 0.0); // members not placed
        let (n, at_build) = (st.spheres.len(), st.spheres.pos.clone());
        let mut snap = Snapshot::default();
        snap.take(&st.bodies, &at_build, &st.spheres.local);
        assert!((snap.off[0] - 2e-5).abs() < 1e-15, "{:e}", snap.off[0]);
        st.update_all_members(); // the members follow: each has moved by 2e-5
        let exact = largest_move(&st.spheres.pos, &at_build);
        assert!((exact - 2e-5).abs() < 1e-15);
        let (v, _) = bound(&st.bodies, n, &snap, &snap).unwrap();
        assert!(v >= exact && v <= exact + allowance(exact), "{v:e}");
        assert!(bound(&st.bodies, n + 1, &snap, &snap).is_none());
        let mut more = st.clone();
        more.bodies.pos.push(Vec3::zeros());
        assert!(bound(&more.bodies, n, &snap, &snap).is_none());
    }
}
