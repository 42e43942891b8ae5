//! The plain sphere law (a linear normal spring and Coulomb friction, the paper's law:
//! [`contact::update_for`] with `PLAIN`) four touching pairs at a time, one AVX lane each.
//!
//! The loop goes over the near pairs in list order as [`contacts::run`] does. The gate test of
//! each pair is scalar ([`GateTest`]) with no branch on its outcome: the pair is written into
//! the group's next slot whether it touches or not, and the group grows by one if it does (on
//! bench scenario A about half of the near pairs touch, an outcome no branch predictor guesses).
//! When [`LANES`] touching pairs are in the group, their laws' parameters are looked up (and,
//! for a contact that forms, its stiffnesses born and its springs zeroed, what `update_for` does
//! first), their geometry and law computed together, one pair per lane, and they are written
//! back pair after pair in list order: the history, the gate, the output slot and the sink. A
//! pair's kernel reads only the positions and velocities of the step and writes only its own
//! history, gate and slot, and the sink gets the contributions in the same order as pair by
//! pair: deferring a pair to the end of its group changes nothing but when it is computed.
//!
//! Bit for bit the pair-by-pair kernel: each lane makes the scalar kernel's IEEE operations in
//! the same order (nalgebra's: `a·b = (a.x b.x + a.y b.y) + a.z b.z`, `|a|² = a·a`,
//! `a × b = (a.y b.z − a.z b.y, …)`, a vector divided by a number component by component), the
//! branches of the scalar law are both computed and one picked per lane, and FMA is never
//! enabled. The tests pin it: a unit test against `update_for` on random contacts, and the
//! AVX-against-baseline comparisons of `tests/deposition.rs` and `tests/shear.rs` (the
//! baseline copy runs the pair-by-pair kernel).
//!
//! Why: the pair-by-pair law is a chain of ~350 instructions on three-vectors, whose
//! components the compiler leaves in scalar registers, and half of the near pairs of a settled
//! packing touch, at random, so the branch on the gate test is mispredicted about every other
//! pair. Measured on bench scenario A (20,000 spheres, 1 thread) side by side with the build
//! before (`bench --scenario A --ours-only --threads 1 --baseline`, medians): full step 1.069 ×,
//! kernel floor 1.227 ×, sphere contacts against the integration of the same steps 1.106 × (7
//! repetitions); 1.06, 1.22 and 1.12 × in an earlier run of 3. The lanes alone, with the branch
//! on the gate test still in the loop, showed no gain in perf's samples (the kernel's against
//! the integration's, 3.25 and 3.32 against 3.28 and 3.34): the law is not the whole cost; the
//! loop around it, the gathers and the stores are most of it.
//!
//! Written with the intrinsics, as [`super::place`] is: arrays of four left to the compiler
//! were split into SSE2 pairs and spilled to the stack there.

use super::contacts::{self, Contribution, Gate, Kernel, Run};
#[cfg(target_arch = "x86_64")]
use super::contacts::{fetch_ahead, left, made, AHEAD};
#[cfg(target_arch = "x86_64")]
use super::simd::{ops, V3};
#[cfg(target_arch = "x86_64")]
use super::world::GateTest;
use super::world::{sphere_sphere, Kin, MaterialTable};
use super::{wide, Vec3};
use crate::physics::contact::Springs;
#[cfg(target_arch = "x86_64")]
use crate::physics::contact::{History, Tangential};

/// Touching pairs computed together, one lane each.
pub const LANES: usize = 4;

/// The sphere–sphere kernel with plain laws, in lanes (where [`Self::for_step`] gives it).
pub(super) struct PlainSpheres<'a> {
    kin: &'a Kin<'a>,
    materials: &'a MaterialTable,
    dt: f64,
}

impl<'a> PlainSpheres<'a> {
    /// The kernel in lanes for this step's sphere pairs: where every law of `materials` is plain
    /// and the loops' AVX copies run ([`wide::avx`]); `None` elsewhere (the pair-by-pair kernel
    /// then runs).
    pub fn for_step(kin: &'a Kin<'a>, materials: &'a MaterialTable, dt: f64) -> Option<Self> {
        (cfg!(target_arch = "x86_64") && materials.is_plain() && wide::avx())
            .then_some(PlainSpheres { kin, materials, dt })
    }
}

impl Kernel for PlainSpheres<'_> {
    #[inline(always)]
    fn run<const WIDE: bool, S: FnMut((u32, u32), &Contribution)>(&self, r: Run, sink: S) -> u64 {
        #[cfg(target_arch = "x86_64")]
        if WIDE {
            wide::assert_avx();
            // SAFETY: the processor has AVX, asserted just above.
            return unsafe { run_avx(self, r, sink) };
        }
        let (kin, m, dt) = (self.kin, self.materials, self.dt);
        let kernel = |(i, j): (u32, u32), g: &mut Gate, s: Springs| {
            sphere_sphere::<true>(kin, m, i as usize, j as usize, g, s, dt)
        };
        contacts::run::<false, _, _>(r, &kernel, sink)
    }
}

/// The touching pairs waiting for their law, one lane each (the first `len`).
#[cfg(target_arch = "x86_64")]
#[derive(Default)]
struct Group {
    len: usize,
    /// List index within the run.
    k: [usize; LANES],
    i: [usize; LANES],
    j: [usize; LANES],
    reference: [f64; LANES],
    mu: [f64; LANES],
    /// All bits set where the normal spring may pull (a bonded pair's bilateral part).
    tension: [i64; LANES],
    /// All bits set where the contact forms this step.
    fresh: [i64; LANES],
}

/// The loop of [`contacts::run`] for the plain sphere law, its touching pairs in lanes.
///
/// # Safety
/// The processor must have AVX.
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
unsafe fn run_avx<S: FnMut((u32, u32), &Contribution)>(
    ker: &PlainSpheres,
    r: Run,
    mut sink: S,
) -> u64 {
    let Run {
        pairs,
        gate,
        hist,
        rolling,
        out,
        live,
        near,
        base,
    } = r.trimmed();
    for m in 0..AHEAD {
        fetch_ahead(near, base, m, gate, hist, out);
    }
    let mut group = Group::default();
    let mut touching = 0;
    for (m, &q) in near.iter().enumerate() {
        fetch_ahead(near, base, m + AHEAD, gate, hist, out);
        let k = q as usize - base;
        let (i, j) = (pairs[k].0 as usize, pairs[k].1 as usize);
        let was_active = gate[k].active;
        // The gate test, with no branch on its outcome: the pair goes into the group's next
        // slot whether it touches or not, and the group grows only if it does.
        let GateTest {
            acts,
            touch,
            reference,
            tension,
        } = GateTest::of(ker.kin, i, j, &gate[k]);
        let l = group.len;
        group.k[l] = k;
        group.i[l] = i;
        group.j[l] = j;
        group.reference[l] = reference;
        group.tension[l] = -(tension as i64);
        group.fresh[l] = -(!was_active as i64);
        group.len += touch as usize;
        if was_active & !touch {
            if acts {
                gate[k].active = false;
            }
            left(true, &mut out[k], &mut live[k]);
        }
        // One call of `finish`, so that the sink is inlined into it (called from two places,
        // the compiler left the sink out of line: 3 % of scenario A's step).
        if group.len == LANES || (group.len > 0 && m + 1 == near.len()) {
            touching += finish(
                ker, &mut group, pairs, gate, hist, rolling, out, live, &mut sink,
            );
        }
    }
    touching
}

/// What the plain law of four pairs gives, one lane each.
#[cfg(target_arch = "x86_64")]
struct Law4 {
    /// The springs after this step, and the normal they now lie against.
    shear: V3,
    normal: V3,
    force: V3,
    torque1: V3,
    torque2: V3,
    fn_signed: std::arch::x86_64::__m256d,
    energy: std::arch::x86_64::__m256d,
}

/// What the law of four pairs reads, one lane each: the two spheres' positions, radii,
/// velocities and their bodies' angular velocities, the history (`shear`, `normal`, `kn`, `ks`),
/// the bond's reference overlap, the friction coefficient and the masks of the pairs whose
/// normal spring may pull and whose contact forms this step.
#[cfg(target_arch = "x86_64")]
struct Pairs4 {
    xi: V3,
    xj: V3,
    ri: std::arch::x86_64::__m256d,
    rj: std::arch::x86_64::__m256d,
    vi: V3,
    vj: V3,
    wi: V3,
    wj: V3,
    shear: V3,
    normal: V3,
    kn: std::arch::x86_64::__m256d,
    ks: std::arch::x86_64::__m256d,
    reference: std::arch::x86_64::__m256d,
    mu: std::arch::x86_64::__m256d,
    tension: std::arch::x86_64::__m256d,
    fresh: std::arch::x86_64::__m256d,
}

/// [`super::world::sphere_sphere`] and [`contact::update_for`] with `PLAIN`, in lanes, after the
/// gate test and (for a contact that forms) the birth of its stiffnesses.
///
/// # Safety
/// The processor must have AVX.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn law4(p: &Pairs4, dt: f64) -> Law4 {
    use ops::*;
    use std::arch::x86_64::*;
    let (mul, sub_, add_) = (_mm256_mul_pd, _mm256_sub_pd, _mm256_add_pd);
    let zero = _mm256_setzero_pd();
    let half = _mm256_set1_pd(0.5);
    let dt_ = _mm256_set1_pd(dt);
    // The geometry (`sphere_sphere`).
    let d = sub(p.xj, p.xi);
    let dist_sq = dot(d, d);
    let sum = add_(p.ri, p.rj);
    let dist = _mm256_sqrt_pd(dist_sq);
    let overlap = sub_(sum, dist);
    let n = div(d, dist);
    // The contact point `xi + n·(ri − overlap/2)` (`point_of`).
    let c = add(p.xi, scale(n, sub_(p.ri, mul(half, overlap))));
    let ci = sub(c, p.xi);
    let cj = sub(c, p.xj);
    let rel_vel = sub(add(p.vj, cross(p.wj, cj)), add(p.vi, cross(p.wi, ci)));
    let ov = sub_(overlap, p.reference);
    let omega_sum = add(p.wi, p.wj);
    // The shear spring turned with the contact, unless the contact forms (`update_for`).
    let orth = cross(p.normal, n);
    let twist = scale(p.normal, mul(mul(dt_, half), dot(p.normal, omega_sum)));
    let s1 = sub(p.shear, cross(p.shear, orth));
    let s2 = sub(s1, cross(s1, twist));
    let shear = pick(s2, splat(0.0), p.fresh);
    // The normal force: `kn·max(overlap, 0)`, or `kn·overlap` where the spring may pull.
    // `max_pd` gives its second operand (0) where the overlap is NaN, as `f64::max` does; the
    // two could differ only on an overlap of −0, which a difference of positive lengths
    // `sum − dist − reference` never is.
    let fn_signed = _mm256_blendv_pd(mul(p.kn, _mm256_max_pd(ov, zero)), mul(p.kn, ov), p.tension);
    let fn_mag = _mm256_andnot_pd(_mm256_set1_pd(-0.0), fn_signed);
    let vt = sub(rel_vel, scale(n, dot(n, rel_vel)));
    // The increment and the Coulomb cap (`tangential_coulomb::update`).
    let shear = sub(shear, scale(vt, mul(p.ks, dt_)));
    let cap = mul(fn_mag, p.mu);
    let max_sq = mul(cap, cap);
    let sq = dot(shear, shear);
    let over = _mm256_cmp_pd::<_CMP_GT_OQ>(sq, max_sq);
    let ratio = _mm256_div_pd(_mm256_sqrt_pd(max_sq), _mm256_sqrt_pd(sq));
    let shear = pick(shear, scale(shear, ratio), over);
    let elastic = mul(mul(half, fn_signed), ov);
    let spring = _mm256_div_pd(mul(half, dot(shear, shear)), p.ks);
    let spring = _mm256_and_pd(spring, _mm256_cmp_pd::<_CMP_GT_OQ>(p.ks, zero));
    let energy = add_(elastic, spring);
    let force = neg(add(scale(n, fn_signed), shear));
    // The torques: the moment of the force, plus (minus) the law's zero couple.
    let torque1 = add(cross(ci, force), splat(0.0));
    let torque2 = sub(neg(cross(cj, force)), splat(0.0));
    Law4 {
        shear,
        normal: n,
        force,
        torque1,
        torque2,
        fn_signed,
        energy,
    }
}

/// The law of the group's pairs in lanes, then each pair's history, gate, output slot and sink
/// in list order; empties the group and returns how many pairs it held.
///
/// # Safety
/// The processor must have AVX.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
#[allow(clippy::too_many_arguments)]
unsafe fn finish<S: FnMut((u32, u32), &Contribution)>(
    ker: &PlainSpheres,
    g: &mut Group,
    pairs: &[(u32, u32)],
    gate: &mut [Gate],
    hist: &mut [History],
    rolling: &mut [Vec3],
    out: &mut [Contribution],
    live: &mut [bool],
    sink: &mut S,
) -> u64 {
    use ops::*;
    use std::arch::x86_64::*;
    const _: () = assert!(
        std::mem::size_of::<History>() == 64
            && std::mem::offset_of!(History, shear) == 0
            && std::mem::offset_of!(History, normal) == 24
            && std::mem::offset_of!(History, kn) == 48
            && std::mem::offset_of!(History, ks) == 56
    );
    let len = g.len;
    let kin = ker.kin;
    for l in 0..len {
        let (k, i, j) = (g.k[l], g.i[l], g.j[l]);
        let law = ker
            .materials
            .law(kin.material[i], kin.material[j])
            .expect("material pair validated at set-up");
        if g.fresh[l] != 0 {
            // What `update_for` does first when a contact forms.
            let p = law.birth(kin.radius[i], Some(kin.radius[j]));
            let h = &mut hist[k];
            (h.kn, h.ks) = (p.kn, p.ks);
            h.shear = Vec3::zeros();
            rolling[k] = Vec3::zeros();
        }
        let Tangential::Coulomb { mu, .. } = law.tangential;
        g.mu[l] = mu;
    }
    // The lanes past the group's pairs repeat its first pair; nothing of theirs is written.
    for l in len..LANES {
        g.k[l] = g.k[0];
        g.i[l] = g.i[0];
        g.j[l] = g.j[0];
        g.reference[l] = g.reference[0];
        g.mu[l] = g.mu[0];
        g.tension[l] = g.tension[0];
        g.fresh[l] = g.fresh[0];
    }
    let bi = g.i.map(|s| kin.body[s] as usize);
    let bj = g.j.map(|s| kin.body[s] as usize);
    // Each history is 8 numbers in a row (shear, normal, kn, ks): two rows of four per pair,
    // transposed into one register per number.
    let row = |l: usize, half: usize| {
        _mm256_loadu_pd(
            (&hist[g.k[l]] as *const History)
                .cast::<f64>()
                .add(4 * half),
        )
    };
    let lo = transpose([row(0, 0), row(1, 0), row(2, 0), row(3, 0)]);
    let hi = transpose([row(0, 1), row(1, 1), row(2, 1), row(3, 1)]);
    let mask = |m: &[i64; LANES]| _mm256_castsi256_pd(_mm256_loadu_si256(m.as_ptr().cast()));
    let p = Pairs4 {
        xi: gather(kin.pos, &g.i),
        xj: gather(kin.pos, &g.j),
        ri: gather1(kin.radius, &g.i),
        rj: gather1(kin.radius, &g.j),
        vi: gather(kin.vel, &g.i),
        vj: gather(kin.vel, &g.j),
        wi: gather(kin.omega, &bi),
        wj: gather(kin.omega, &bj),
        shear: V3 {
            x: lo[0],
            y: lo[1],
            z: lo[2],
        },
        normal: V3 {
            x: lo[3],
            y: hi[0],
            z: hi[1],
        },
        kn: hi[2],
        ks: hi[3],
        reference: _mm256_loadu_pd(g.reference.as_ptr()),
        mu: _mm256_loadu_pd(g.mu.as_ptr()),
        tension: mask(&g.tension),
        fresh: mask(&g.fresh),
    };
    let f = law4(&p, ker.dt);
    // The histories back, row by row (`kn` and `ks` as read).
    let lo = transpose([f.shear.x, f.shear.y, f.shear.z, f.normal.x]);
    let hi = transpose([f.normal.y, f.normal.z, p.kn, p.ks]);
    for l in 0..len {
        let at = (&mut hist[g.k[l]] as *mut History).cast::<f64>();
        _mm256_storeu_pd(at, lo[l]);
        _mm256_storeu_pd(at.add(4), hi[l]);
    }
    let mut a = [[0.0f64; LANES]; 11];
    let regs = [
        f.force.x,
        f.force.y,
        f.force.z,
        f.torque1.x,
        f.torque1.y,
        f.torque1.z,
        f.torque2.x,
        f.torque2.y,
        f.torque2.z,
        f.fn_signed,
        f.energy,
    ];
    for (a, r) in a.iter_mut().zip(regs) {
        _mm256_storeu_pd(a.as_mut_ptr(), r);
    }
    for (l, &k) in g.k[..len].iter().enumerate() {
        let c = Contribution {
            force: Vec3::new(a[0][l], a[1][l], a[2][l]),
            torque1: Vec3::new(a[3][l], a[4][l], a[5][l]),
            torque2: Vec3::new(a[6][l], a[7][l], a[8][l]),
            fn_mag: a[9][l],
            energy: a[10][l],
        };
        gate[k].active = true;
        made(c, pairs[k], &mut out[k], &mut live[k], sink);
    }
    g.len = 0;
    len as u64
}

#[cfg(all(test, target_arch = "x86_64"))]
mod tests {
    use super::ops::{gather, gather1};
    use super::*;
    use crate::physics::bond::parallel_bond::LinearPart;
    use crate::physics::contact;
    use rand::{Rng, SeedableRng};

    fn bits(v: &Vec3) -> [u64; 3] {
        [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
    }

    /// Random contacts, fresh and old, touching deeply and barely, sliding and sticking, bonded
    /// with a pulling or a compressive linear part: the law in lanes, given its inputs through
    /// `gather` as `finish` gives them, makes the pair-by-pair kernel's bits
    /// (`sphere_sphere::<true>`), history and contribution, in every lane. No tolerance: bit for
    /// bit.
    #[test]
    fn the_law_in_lanes_is_the_scalar_kernel_bit_for_bit() {
        if !wide::avx() {
            eprintln!("no AVX on this processor: the law in lanes is not run");
            return;
        }
        let law = contact::plain_law();
        assert!(law.is_plain());
        let materials = MaterialTable {
            names: vec!["grain".into()],
            density: vec![2650.0],
            laws: vec![Some(law)],
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let v = |s: f64, rng: &mut rand_pcg::Pcg64| {
            Vec3::new(
                rng.gen_range(-s..s),
                rng.gen_range(-s..s),
                rng.gen_range(-s..s),
            )
        };
        let dt = 1e-6;
        // Pair `l` of a group of four is spheres `l` and `l + 4`, each its own body.
        let (first, second) = ([0, 1, 2, 3], [4, 5, 6, 7]);
        let mut compared = [0usize; 3];
        for _ in 0..4000 {
            // Four pairs of spheres of radius ~0.5 mm, overlapping by up to ~2 %, their
            // histories as after some steps of contact, or as `finish` leaves them for a
            // contact that forms (stiffnesses born, shear zero).
            let (mut pos, mut radius) = (vec![Vec3::zeros(); 8], vec![0.0; 8]);
            let vel: Vec<Vec3> = (0..8).map(|_| v(0.1, &mut rng)).collect();
            let omega: Vec<Vec3> = (0..8).map(|_| v(100.0, &mut rng)).collect();
            let mut gates = Vec::new();
            let mut hist = Vec::new();
            for l in 0..LANES {
                let (ri, rj) = (rng.gen_range(4e-4..6e-4), rng.gen_range(4e-4..6e-4));
                let dir = v(1.0, &mut rng).normalize();
                let gap = rng.gen_range(-0.02..0.0) * (ri + rj);
                pos[l] = v(1e-2, &mut rng);
                pos[l + 4] = pos[l] + dir * (ri + rj + gap);
                (radius[l], radius[l + 4]) = (ri, rj);
                let fresh = rng.gen_bool(0.2);
                let (reference, part) = match rng.gen_range(0..5) {
                    0 => (rng.gen_range(0.0..1e-5), Some(LinearPart::Bilateral)),
                    1 => (rng.gen_range(0.0..1e-5), Some(LinearPart::Compression)),
                    _ => (0.0, None),
                };
                gates.push(Gate {
                    reference,
                    part,
                    active: !fresh,
                });
                let p = law.birth(ri, Some(rj));
                let normal = (dir + v(1e-3, &mut rng)).normalize();
                let mut shear = v(1.0, &mut rng) * (p.kn * 1e-6 * rng.gen_range(0.0..2.0));
                shear -= normal * normal.dot(&shear);
                hist.push(History {
                    shear: if fresh { Vec3::zeros() } else { shear },
                    normal,
                    kn: p.kn,
                    ks: p.ks,
                });
            }
            let kin = Kin {
                pos: &pos,
                vel: &vel,
                radius: &radius,
                body: &[0, 1, 2, 3, 4, 5, 6, 7],
                material: &[0; 8],
                omega: &omega,
                mass: &[1.0; 8],
            };
            let lanes_of = |f: &dyn Fn(usize) -> f64| unsafe {
                gather1(&(0..LANES).map(f).collect::<Vec<_>>(), &first)
            };
            let vecs_of = |f: &dyn Fn(usize) -> Vec3| unsafe {
                gather(&(0..LANES).map(f).collect::<Vec<_>>(), &first)
            };
            let mask = |b: bool| if b { f64::from_bits(u64::MAX) } else { 0.0 };
            let terms: Vec<(f64, bool)> = gates
                .iter()
                .map(|g| match g.part {
                    Some(part) => part.contact_terms(g.reference).unwrap(),
                    None => (0.0, false),
                })
                .collect();
            let p = unsafe {
                Pairs4 {
                    xi: gather(&pos, &first),
                    xj: gather(&pos, &second),
                    ri: gather1(&radius, &first),
                    rj: gather1(&radius, &second),
                    vi: gather(&vel, &first),
                    vj: gather(&vel, &second),
                    wi: gather(&omega, &first),
                    wj: gather(&omega, &second),
                    shear: vecs_of(&|l| hist[l].shear),
                    normal: vecs_of(&|l| hist[l].normal),
                    kn: lanes_of(&|l| hist[l].kn),
                    ks: lanes_of(&|l| hist[l].ks),
                    reference: lanes_of(&|l| terms[l].0),
                    mu: lanes_of(&|_| 0.5),
                    tension: lanes_of(&|l| mask(terms[l].1)),
                    fresh: lanes_of(&|l| mask(!gates[l].active)),
                }
            };
            let f = unsafe { law4(&p, dt) };
            let lane = |r: std::arch::x86_64::__m256d| {
                let mut a = [0.0; LANES];
                unsafe { std::arch::x86_64::_mm256_storeu_pd(a.as_mut_ptr(), r) };
                a
            };
            let lane3 = |r: V3, l: usize| Vec3::new(lane(r.x)[l], lane(r.y)[l], lane(r.z)[l]);
            for l in 0..LANES {
                let fresh = !gates[l].active;
                let (mut h, mut rolling, mut gate) = (hist[l], Vec3::zeros(), gates[l]);
                let springs = Springs {
                    hist: &mut h,
                    rolling: &mut rolling,
                };
                // A pair the gate finds apart (a compressive part beyond its reference) never
                // reaches the lanes.
                let Some(c) =
                    sphere_sphere::<true>(&kin, &materials, l, l + 4, &mut gate, springs, dt)
                else {
                    continue;
                };
                let case = format!("lane {l}, fresh {fresh}, gate {:?}", gates[l]);
                assert_eq!(bits(&lane3(f.shear, l)), bits(&h.shear), "shear, {case}");
                assert_eq!(bits(&lane3(f.normal, l)), bits(&h.normal), "normal, {case}");
                assert_eq!(bits(&lane3(f.force, l)), bits(&c.force), "force, {case}");
                assert_eq!(
                    bits(&lane3(f.torque1, l)),
                    bits(&c.torque1),
                    "torque 1, {case}"
                );
                assert_eq!(
                    bits(&lane3(f.torque2, l)),
                    bits(&c.torque2),
                    "torque 2, {case}"
                );
                let (fn_l, e_l) = (lane(f.fn_signed)[l], lane(f.energy)[l]);
                assert_eq!(fn_l.to_bits(), c.fn_mag.to_bits(), "normal force, {case}");
                assert_eq!(e_l.to_bits(), c.energy.to_bits(), "energy, {case}");
                // On the Coulomb cap the spring's length is μ·|Fn| up to the rounding of its
                // rescaling (a few ulp): 1e-12 tells a capped spring from a sticking one.
                let sliding = h.shear.norm() >= 0.5 * c.fn_mag.abs() * (1.0 - 1e-12);
                compared[match (fresh, sliding) {
                    (true, _) => 0,
                    (false, true) => 1,
                    (false, false) => 2,
                }] += 1;
            }
        }
        // Each branch of the law taken many times (fresh, sliding on the cap, sticking).
        assert!(compared.iter().all(|&c| c > 500), "{compared:?}");
    }
}
