//! Time integration: the leapfrog of YADE's NewtonIntegrator (velocities at half steps).
//!
//! Translation: `a = F/m + g`, local damping on `a`, blocked components zeroed,
//! `v(n+½) = v(n−½) + dt·a`, `x(n+1) = x(n) + dt·v(n+½)`.
//!
//! Rotation of spherical bodies: `α = T/I`, damped and blocked like `a`, `ω += dt·α`,
//! `q ← Q(ω·dt)·q` with `Q` the rotation by angle `|ω|dt` about `ω`.
//!
//! Rotation of aspherical bodies (clumps): Euler's equations in the principal frame by the
//! quaternion leapfrog of Fincham (1992), the scheme of YADE's `leapfrogAsphericalRotate`: the
//! global angular momentum `L` is the state; with `A(q) = R(q)ᵀ`,
//! `ω_b(n) = I⁻¹·A(q(n))·(L + ½dt·T)`, `q(n+½) = q + ½dt·q̇(ω_b(n), q)`, `L(n+½) = L + dt·T`,
//! `ω_b(n+½) = I⁻¹·A(q(n+½))·L(n+½)`, `q(n+1) = q + dt·q̇(ω_b(n+½), q(n+½))`, normalised, and
//! `ω(n+½) = R(q(n+1))·ω_b(n+½)`. Torque-free, `L` is conserved exactly and the energy to
//! O((|ω|dt)²). YADE uses `A(q(n))` in the fourth formula, which makes its scheme first order in
//! energy; [`RotationScheme::Yade`] reproduces that for cross-checks.

use super::state::{dof, Bodies};
use super::{Quat, Vec3};
use crate::physics::forcing::{damping_local, gravity};
use nalgebra::Quaternion;

/// Quaternion derivative `q̇ = ½·q ⊗ (0, ω_b)` for a body-frame angular velocity.
#[inline]
fn dot_q(w: &Vec3, q: &Quaternion<f64>) -> Quaternion<f64> {
    Quaternion::new(
        (-q.i * w[0] - q.j * w[1] - q.k * w[2]) * 0.5,
        (q.w * w[0] - q.k * w[1] + q.j * w[2]) * 0.5,
        (q.k * w[0] + q.w * w[1] - q.i * w[2]) * 0.5,
        (-q.j * w[0] + q.i * w[1] + q.w * w[2]) * 0.5,
    )
}

#[inline]
fn block_translation(mask: u8, v: &mut Vec3) {
    if mask & dof::X != 0 {
        v[0] = 0.0;
    }
    if mask & dof::Y != 0 {
        v[1] = 0.0;
    }
    if mask & dof::Z != 0 {
        v[2] = 0.0;
    }
}

#[inline]
fn block_rotation(mask: u8, v: &mut Vec3) {
    if mask & dof::RX != 0 {
        v[0] = 0.0;
    }
    if mask & dof::RY != 0 {
        v[1] = 0.0;
    }
    if mask & dof::RZ != 0 {
        v[2] = 0.0;
    }
}

/// Scheme for the rotation of aspherical bodies.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum RotationScheme {
    /// Fincham's (1992) leapfrog: `L(n+½)` is mapped to the body frame with the orientation at
    /// the half step `q(n+½)`. Second order: torque-free, energy error O((|ω|dt)²), bounded.
    #[default]
    Fincham,
    /// YADE 2023.02a's `leapfrogAsphericalRotate`, which maps `L(n+½)` with the orientation at
    /// step `n`. First order (energy error O(|ω|dt), measured in `tests/physics_analytic.rs`);
    /// offered so clump cases can be compared with YADE to round-off.
    Yade,
}

/// Per-body integration settings.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    pub dt: f64,
    pub gravity: Vec3,
    pub damping: f64,
    pub rotation: RotationScheme,
    /// Whether spherical bodies turn their orientation by `ω·dt` (see
    /// [`crate::engine::World::sphere_orientation`]). A sphere's orientation acts on nothing:
    /// without it, every other variable evolves bit for bit as with it.
    pub turn_spheres: bool,
}

/// Kinetic energy of a body at the full step `n` (velocities synchronised with positions:
/// `v(n) = v(n−½) + ½dt·a(n)`), computed during the update.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct KineticEnergy {
    pub translational: f64,
    pub rotational: f64,
}

/// Advances body `b` by one step. Returns its kinetic energy at the start of the step.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn advance_body(
    s: &Settings,
    mass: f64,
    inertia: &Vec3,
    aspherical: bool,
    blocked: u8,
    force: &Vec3,
    torque: &Vec3,
    pos: &mut Vec3,
    vel: &mut Vec3,
    omega: &mut Vec3,
    ang_mom: &mut Vec3,
    ori: &mut Quat,
) -> KineticEnergy {
    let body = Body {
        mass,
        inertia,
        aspherical,
        blocked,
        force,
        torque,
    };
    let (ke, spin) = advance_rates(s, &body, pos, vel, omega, ang_mom, ori);
    if !aspherical {
        if !s.turn_spheres {
            return ke;
        }
        if let Some((axis, half)) = turn_axis(s.dt, omega) {
            apply_turn(&axis, half.sin_cos(), ori);
        }
    } else if let Some(mut spin) = spin {
        spin.middle(s, inertia, ang_mom, ori);
        spin.end(omega, ori);
    }
    ke
}

/// A spherical body turns by `ω·dt`: `q ← Q(ω·dt)·q`, the rotation by the angle `|ω|dt` about
/// `ω`, in three parts that [`advance_all`] runs each over a group of bodies (the norm, the
/// division and the sine and cosine are one long chain of dependent operations, which on its
/// own in the loop left the processor waiting on each body in turn). The first part: the axis
/// and half the angle, or `None` for `ω = 0`.
#[inline(always)]
fn turn_axis(dt: f64, omega: &Vec3) -> Option<(Vec3, f64)> {
    let angle = omega.norm();
    (angle > 0.0).then(|| (omega / angle, angle * dt / 2.0))
}

/// The last part of the turn ([`turn_axis`]), given the sine and cosine of the half angle:
/// `q ← (cos, axis·sin)·q`, the operations of nalgebra's `from_axis_angle` and product.
#[inline(always)]
fn apply_turn(axis: &Vec3, (sin, cos): (f64, f64), ori: &mut Quat) {
    *ori = Quat::new_unchecked(Quaternion::from_parts(cos, axis * sin)) * *ori;
}

/// The rotation of an aspherical body between the three stages of its update (see the module
/// documentation): [`advance_rates`] damps the torque, advances `L` and makes `q(n+½)`;
/// [`Spin::middle`] makes `ω_b(n+½)` and `q(n+1)`; [`Spin::end`] normalises `q(n+1)` and
/// maps `ω` to the global frame. One chain of dependent operations (two normalisations, two
/// divisions by the inertia, three rotations of a vector) cut in three, so that
/// [`advance_all`] can run each stage over a group of bodies and the processor overlaps them.
#[derive(Debug, Clone, Copy)]
struct Spin {
    /// `q(n)`.
    q: Quaternion<f64>,
    /// `q(n+½)`, not normalised.
    q_half: Quaternion<f64>,
    /// `ω_b(n+½)`, from [`Spin::middle`].
    w_b_half: Vec3,
    /// `q(n+1)` before normalisation, from [`Spin::middle`].
    q_new: Quaternion<f64>,
}

impl Spin {
    /// Second stage: `ω_b(n+½) = I⁻¹·A·L(n+½)` and `q(n+1) = q + dt·q̇(ω_b(n+½), q(n+½))`, with
    /// `ang_mom` already `L(n+½)` and `ori` still `q(n)`.
    #[inline(always)]
    fn middle(&mut self, s: &Settings, inertia: &Vec3, ang_mom: &Vec3, ori: &Quat) {
        let l_b_half = match s.rotation {
            RotationScheme::Fincham => {
                Quat::from_quaternion(self.q_half).inverse_transform_vector(ang_mom)
            }
            RotationScheme::Yade => ori.inverse().transform_vector(ang_mom),
        };
        self.w_b_half = l_b_half.component_div(inertia);
        self.q_new = self.q + dot_q(&self.w_b_half, &self.q_half) * s.dt;
    }

    /// Last stage: `q(n+1)` normalised and `ω(n+½) = R(q(n+1))·ω_b(n+½)`.
    #[inline(always)]
    fn end(&self, omega: &mut Vec3, ori: &mut Quat) {
        *ori = Quat::from_quaternion(self.q_new);
        *omega = ori.transform_vector(&self.w_b_half);
    }
}

/// What a body's update reads and does not change: its mass properties, its blocked degrees
/// of freedom and the force and moment on it.
struct Body<'a> {
    mass: f64,
    inertia: &'a Vec3,
    aspherical: bool,
    blocked: u8,
    force: &'a Vec3,
    torque: &'a Vec3,
}

/// [`advance_body`] but for the orientation: the turn of a spherical body ([`turn_axis`],
/// [`apply_turn`]) and the last two stages of an aspherical one ([`Spin`], returned when its
/// rotation is free) are left to the caller.
#[inline(always)]
fn advance_rates(
    s: &Settings,
    b: &Body,
    pos: &mut Vec3,
    vel: &mut Vec3,
    omega: &mut Vec3,
    ang_mom: &mut Vec3,
    ori: &Quat,
) -> (KineticEnergy, Option<Spin>) {
    let (mass, inertia, aspherical, blocked) = (b.mass, b.inertia, b.aspherical, b.blocked);
    let (force, torque) = (b.force, b.torque);
    let dt = s.dt;
    let mut ke = KineticEnergy::default();
    // Translation.
    let mut a = if blocked & (dof::X | dof::Y | dof::Z) == (dof::X | dof::Y | dof::Z) {
        Vec3::zeros()
    } else {
        gravity::acceleration(force, 1.0 / mass, &s.gravity)
    };
    damping_local::damp_acceleration(s.damping, dt, vel, &mut a);
    block_translation(blocked, &mut a);
    let v_sync = *vel + a * (0.5 * dt);
    ke.translational = 0.5 * mass * v_sync.norm_squared();
    *vel += a * dt;
    *pos += *vel * dt;
    // Rotation.
    if !aspherical {
        let mut alpha = torque.component_div(inertia);
        damping_local::damp_acceleration(s.damping, dt, omega, &mut alpha);
        block_rotation(blocked, &mut alpha);
        let w_sync = *omega + alpha * (0.5 * dt);
        ke.rotational = 0.5 * w_sync.dot(&inertia.component_mul(&w_sync));
        *omega += alpha * dt;
        *ang_mom = inertia.component_mul(omega);
        (ke, None)
    } else if blocked & (dof::RX | dof::RY | dof::RZ) != (dof::RX | dof::RY | dof::RZ) {
        let mut t = *torque;
        damping_local::damp_torque(s.damping, omega, &mut t);
        let q = *ori.quaternion();
        let l_n = *ang_mom + t * (0.5 * dt);
        let l_b_n = ori.inverse().transform_vector(&l_n);
        let w_b_n = l_b_n.component_div(inertia);
        ke.rotational = 0.5 * l_b_n.dot(&w_b_n);
        let q_half = q + dot_q(&w_b_n, &q) * (0.5 * dt);
        *ang_mom += t * dt;
        let spin = Spin {
            q,
            q_half,
            w_b_half: Vec3::zeros(),
            q_new: q,
        };
        (ke, Some(spin))
    } else {
        (ke, None)
    }
}

/// Bodies advanced together by [`advance_all`]: the rates of the group first, then the
/// spherical bodies' turns and the aspherical ones' later stages, each over the group, so that
/// the processor overlaps the bodies' long chains of dependent operations. 16 was the fastest
/// of 4, 8, 16 and 32 on 20,000 spherical bodies (integration alone, 1 thread).
const GROUP: usize = 16;

/// Advances all bodies (parallel over bodies; each body's update is independent, so the result
/// does not depend on the thread count). Returns nothing; kinetic energies go to `ke`.
pub fn advance_all(s: &Settings, b: &mut Bodies, ke: &mut Vec<KineticEnergy>) {
    advance_all_with(s, b, ke, super::wide::avx());
}

/// [`advance_all`], the groups compiled for AVX when `wide` (which only a processor with AVX may
/// ask for, see [`super::wide`]).
fn advance_all_with(s: &Settings, b: &mut Bodies, ke: &mut Vec<KineticEnergy>, wide: bool) {
    use rayon::prelude::*;
    let n = b.len();
    ke.resize(n, KineticEnergy::default());
    let Bodies {
        pos,
        vel,
        omega,
        ang_mom,
        ori,
        mass,
        inertia,
        aspherical,
        blocked,
        force,
        torque,
        ..
    } = b;
    (
        pos.par_chunks_mut(GROUP),
        vel.par_chunks_mut(GROUP),
        omega.par_chunks_mut(GROUP),
        ang_mom.par_chunks_mut(GROUP),
        ori.par_chunks_mut(GROUP),
        ke.par_chunks_mut(GROUP),
    )
        .into_par_iter()
        .with_min_len(super::grain::BODIES / GROUP)
        .enumerate()
        .for_each(|(c, (p, v, w, l, q, e))| {
            let at = c * GROUP;
            let m = p.len();
            let fixed = Fixed {
                mass: &mass[at..at + m],
                inertia: &inertia[at..at + m],
                aspherical: &aspherical[at..at + m],
                blocked: &blocked[at..at + m],
                force: &force[at..at + m],
                torque: &torque[at..at + m],
            };
            let group = Group { p, v, w, l, q, e };
            #[cfg(target_arch = "x86_64")]
            if wide {
                super::wide::assert_avx();
                // SAFETY: the processor has AVX, asserted just above.
                unsafe { advance_group_avx(s, &fixed, group) };
                return;
            }
            let _ = wide;
            advance_group::<false>(s, &fixed, group);
        });
}

/// What [`advance_group`] reads of a group of bodies and does not change.
struct Fixed<'a> {
    mass: &'a [f64],
    inertia: &'a [Vec3],
    aspherical: &'a [bool],
    blocked: &'a [u8],
    force: &'a [Vec3],
    torque: &'a [Vec3],
}

/// What [`advance_group`] updates of a group of bodies, and their kinetic energies.
struct Group<'a> {
    p: &'a mut [Vec3],
    v: &'a mut [Vec3],
    w: &'a mut [Vec3],
    l: &'a mut [Vec3],
    q: &'a mut [Quat],
    e: &'a mut [KineticEnergy],
}

/// [`advance_group`] compiled for AVX ([`super::wide`]).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn advance_group_avx(s: &Settings, fixed: &Fixed, group: Group) {
    advance_group::<true>(s, fixed, group);
}

/// One group of at most [`GROUP`] bodies of [`advance_all`]. With `WIDE` (only in
/// [`advance_group_avx`]), runs of four spherical bodies have their rates made in AVX lanes
/// ([`spheres4`]).
#[inline(always)]
fn advance_group<const WIDE: bool>(s: &Settings, fixed: &Fixed, group: Group) {
    let Fixed {
        mass,
        inertia,
        aspherical,
        blocked,
        force,
        torque,
    } = *fixed;
    let Group { p, v, w, l, q, e } = group;
    let m = p.len();
    let mut spins: [Option<Spin>; GROUP] = [None; GROUP];
    let mut k = 0;
    while k < m {
        #[cfg(target_arch = "x86_64")]
        if WIDE && k + LANES <= m && !aspherical[k..k + LANES].contains(&true) {
            // SAFETY: `WIDE` is only given by `advance_group_avx`, which runs only where the
            // processor has AVX (asserted by its caller) and into which this is inlined.
            unsafe { spheres4(s, fixed, (p, v, w, l, e), k) };
            k += LANES;
            continue;
        }
        let body = Body {
            mass: mass[k],
            inertia: &inertia[k],
            aspherical: aspherical[k],
            blocked: blocked[k],
            force: &force[k],
            torque: &torque[k],
        };
        (e[k], spins[k]) =
            advance_rates(s, &body, &mut p[k], &mut v[k], &mut w[k], &mut l[k], &q[k]);
        k += 1;
    }
    if spins.iter().any(Option::is_some) {
        for k in 0..m {
            if let Some(spin) = spins[k].as_mut() {
                spin.middle(s, &inertia[k], &l[k], &q[k]);
            }
        }
        for k in 0..m {
            if let Some(spin) = spins[k] {
                spin.end(&mut w[k], &mut q[k]);
            }
        }
    }
    // The turns of the spherical bodies in three passes over the group.
    if !s.turn_spheres {
        return;
    }
    let mut turns: [Option<(Vec3, f64)>; GROUP] = [None; GROUP];
    for k in 0..m {
        if !aspherical[k] {
            turns[k] = turn_axis(s.dt, &w[k]);
        }
    }
    let mut sc = [(0.0, 0.0); GROUP];
    for k in 0..m {
        if let Some((_, half)) = turns[k] {
            sc[k] = half.sin_cos();
        }
    }
    for k in 0..m {
        if let Some((axis, _)) = turns[k] {
            apply_turn(&axis, sc[k], &mut q[k]);
        }
    }
}

/// Spherical bodies whose rates [`spheres4`] makes together, one AVX lane each (read by the
/// tests on any processor).
#[cfg_attr(not(target_arch = "x86_64"), allow(dead_code))]
const LANES: usize = 4;

/// What [`spheres4`] updates of a group: positions, velocities, angular velocities, angular
/// momenta and kinetic energies.
#[cfg(target_arch = "x86_64")]
type Rates<'a> = (
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [Vec3],
    &'a mut [KineticEnergy],
);

/// [`advance_rates`] of the four spherical bodies `k..k + 4` of a group, one AVX lane each;
/// their kinetic energies into `e`. Each lane makes the scalar update's IEEE operations in the
/// same order (nalgebra's: a vector times a number and a vector divided by a vector component
/// by component, `a·b = (a.x b.x + a.y b.y) + a.z b.z`, `|a|² = a·a`); the damping's sign is
/// picked by masks (1, −1, or +0 for zero and NaN, as `sign` gives), and a blocked component
/// is set to +0 as `block_translation` and `block_rotation` set it. A body whose translation
/// is all blocked gets `a = 0` in the scalar update before its damping; here its `F/m + g` is
/// damped and then set to +0, the same +0 (the damping changes no other component). The unit
/// test `advance_all_is_advance_body_bit_for_bit` pins the bits.
///
/// Why: the compiler leaves the scalar update's three-vectors in scalar and two-wide registers;
/// on bench scenario A it was a fifth of the step (18–20 ns a body on 1,000, 3,000 and 20,000
/// spheres alike: not the memory, the arithmetic). In lanes the update went from 15.3 to
/// 6.4–8.0 % of A's samples under perf.
///
/// # Safety
/// The processor must have AVX; `k + 4` must not exceed the group.
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn spheres4(s: &Settings, fixed: &Fixed, (p, v, w, l, e): Rates, k: usize) {
    use super::simd::{ops::*, V3};
    use std::arch::x86_64::*;
    let r = k..k + LANES;
    let mul = _mm256_mul_pd;
    let dt = _mm256_set1_pd(s.dt);
    let half_dt = _mm256_set1_pd(0.5 * s.dt);
    let half = _mm256_set1_pd(0.5);
    let blocked = &fixed.blocked[r.clone()];
    let damping = s.damping;
    // Translation.
    let mass = _mm256_loadu_pd(fixed.mass[r.clone()].as_ptr());
    let inv_m = _mm256_div_pd(_mm256_set1_pd(1.0), mass);
    let g = V3 {
        x: _mm256_set1_pd(s.gravity.x),
        y: _mm256_set1_pd(s.gravity.y),
        z: _mm256_set1_pd(s.gravity.z),
    };
    let vel = load4(&v[r.clone()]);
    let a = add(scale(load4(&fixed.force[r.clone()]), inv_m), g);
    let a = block4(
        blocked,
        [dof::X, dof::Y, dof::Z],
        damp4(damping, half_dt, vel, a),
    );
    let v_sync = add(vel, scale(a, half_dt));
    let translational = mul(mul(half, mass), dot(v_sync, v_sync));
    let vel = add(vel, scale(a, dt));
    store4(&mut v[r.clone()], vel);
    let pos = add(load4(&p[r.clone()]), scale(vel, dt));
    store4(&mut p[r.clone()], pos);
    // Rotation.
    let inertia = load4(&fixed.inertia[r.clone()]);
    let omega = load4(&w[r.clone()]);
    let alpha = load4(&fixed.torque[r.clone()]);
    let alpha = comp_div(alpha, inertia);
    let alpha = damp4(damping, half_dt, omega, alpha);
    let alpha = block4(blocked, [dof::RX, dof::RY, dof::RZ], alpha);
    let w_sync = add(omega, scale(alpha, half_dt));
    let rotational = mul(half, dot(w_sync, comp_mul(inertia, w_sync)));
    let omega = add(omega, scale(alpha, dt));
    store4(&mut w[r.clone()], omega);
    store4(&mut l[r.clone()], comp_mul(inertia, omega));
    let (mut t, mut o) = ([0.0; LANES], [0.0; LANES]);
    _mm256_storeu_pd(t.as_mut_ptr(), translational);
    _mm256_storeu_pd(o.as_mut_ptr(), rotational);
    for (n, e) in e[r].iter_mut().enumerate() {
        *e = KineticEnergy {
            translational: t[n],
            rotational: o[n],
        };
    }
}

/// `damping_local::damp_acceleration` in lanes: `a ← a·(1 − d·sign(a·(v + ½dt·a)))`, the sign
/// 1, −1 or +0 (for zero and NaN) by masks.
///
/// # Safety
/// The processor must have AVX (inlined into an AVX loop).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn damp4(
    d: f64,
    half_dt: std::arch::x86_64::__m256d,
    v: super::simd::V3,
    a: super::simd::V3,
) -> super::simd::V3 {
    use std::arch::x86_64::*;
    #[inline(always)]
    unsafe fn c(v: __m256d, a: __m256d, k: [__m256d; 5]) -> __m256d {
        let [one, minus, zero, d, half_dt] = k;
        let x = _mm256_mul_pd(a, _mm256_add_pd(v, _mm256_mul_pd(half_dt, a)));
        let sign = _mm256_or_pd(
            _mm256_and_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(x, zero), one),
            _mm256_and_pd(_mm256_cmp_pd::<_CMP_LT_OQ>(x, zero), minus),
        );
        _mm256_mul_pd(a, _mm256_sub_pd(one, _mm256_mul_pd(d, sign)))
    }
    if d == 0.0 {
        return a;
    }
    let k = [
        _mm256_set1_pd(1.0),
        _mm256_set1_pd(-1.0),
        _mm256_setzero_pd(),
        _mm256_set1_pd(d),
        half_dt,
    ];
    super::simd::V3 {
        x: c(v.x, a.x, k),
        y: c(v.y, a.y, k),
        z: c(v.z, a.z, k),
    }
}

/// `block_translation` or `block_rotation` in lanes: component `c` set to +0 in the lanes
/// whose `blocked` has `bits[c]`.
///
/// # Safety
/// The processor must have AVX (inlined into an AVX loop).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
unsafe fn block4(blocked: &[u8], bits: [u8; 3], a: super::simd::V3) -> super::simd::V3 {
    use std::arch::x86_64::*;
    #[inline(always)]
    unsafe fn mask(blocked: &[u8], bit: u8) -> __m256d {
        let m = |b: u8| -((b & bit != 0) as i64);
        _mm256_castsi256_pd(_mm256_set_epi64x(
            m(blocked[3]),
            m(blocked[2]),
            m(blocked[1]),
            m(blocked[0]),
        ))
    }
    if blocked[..LANES].iter().all(|&b| b == 0) {
        return a;
    }
    super::simd::V3 {
        x: _mm256_andnot_pd(mask(blocked, bits[0]), a.x),
        y: _mm256_andnot_pd(mask(blocked, bits[1]), a.y),
        z: _mm256_andnot_pd(mask(blocked, bits[2]), a.z),
    }
}

#[cfg(test)]
mod tests {
    use super::super::wide::avx;
    use super::*;
    use rand::{Rng, SeedableRng};

    /// A pool of `threads` threads.
    fn pool(threads: usize) -> rayon::ThreadPool {
        rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap()
    }

    /// Bodies of every kind the integrator branches on (spherical, aspherical, at rest, some
    /// degrees of freedom blocked, all blocked), in a count that leaves a part group at the end:
    /// in the first two groups every third body aspherical, after them one in eleven, so that
    /// runs of four spherical bodies (the AVX lanes' case, blocked ones and ones at rest among
    /// them) come between clumps and at a group's end.
    fn mixed_bodies(n: usize) -> Bodies {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut v = |s: f64| Vec3::new(rng.gen(), rng.gen(), rng.gen()).map(|x: f64| s * (x - 0.5));
        let mut b = Bodies::default();
        for k in 0..n {
            let aspherical = if k < 2 * GROUP {
                k % 3 == 1
            } else {
                k % 11 == 1
            };
            b.pos.push(v(1e-2));
            b.pos0.push(Vec3::zeros());
            b.vel.push(v(1e-2));
            b.omega
                .push(if k % 5 == 4 { Vec3::zeros() } else { v(10.0) });
            b.ang_mom.push(v(1e-12));
            b.ori.push(Quat::from_scaled_axis(v(3.0)));
            b.mass.push(1e-6 * (1.0 + k as f64 / n as f64));
            b.inertia.push(if aspherical {
                Vec3::new(1e-13, 2e-13, 3e-13)
            } else {
                Vec3::repeat(1e-13)
            });
            b.aspherical.push(aspherical);
            b.blocked.push(match k % 7 {
                1 => dof::Y,
                3 => dof::X | dof::RZ,
                5 => dof::ALL,
                6 => dof::RZ,
                _ => 0,
            });
            b.members.push((k as u32, 1));
            b.force
                .push(if k % 5 == 4 { Vec3::zeros() } else { v(1e-5) });
            b.torque
                .push(if k % 5 == 4 { Vec3::zeros() } else { v(1e-12) });
        }
        b
    }

    /// The grouped update of [`advance_all`] (the rates of a group first, then the aspherical
    /// bodies' later stages and the spherical ones' turns, each over the group) does the
    /// operations of [`advance_body`] body by body: every state variable and kinetic energy
    /// agrees to the bit, for both rotation schemes, on 1 thread and on 2, compiled for any
    /// processor and for AVX (where the processor has it); and a spherical
    /// body's turn is nalgebra's rotation about ω, as before the turn was cut in parts.
    #[test]
    fn advance_all_is_advance_body_bit_for_bit() {
        use RotationScheme::{Fincham, Yade};
        for (rotation, damping) in [(Fincham, 0.7), (Yade, 0.7), (Fincham, 0.0)] {
            let s = Settings {
                dt: 1e-4,
                gravity: Vec3::new(0.0, 0.0, -9.81),
                damping,
                rotation,
                turn_spheres: true,
            };
            let n = 8 * GROUP + 5;
            let mut one = mixed_bodies(n);
            // The AVX lanes' case is there: four spherical bodies in a row within a group,
            // some blocked and some at rest.
            let quads: Vec<usize> = (0..=n - LANES)
                .filter(|&k| k % GROUP + LANES <= GROUP)
                .filter(|&k| !one.aspherical[k..k + LANES].contains(&true))
                .collect();
            let some_quad_has =
                |f: &dyn Fn(usize) -> bool| quads.iter().any(|&k| (k..k + LANES).any(f));
            assert!(quads.len() > 20);
            assert!(some_quad_has(&|b| one.blocked[b] == dof::ALL));
            assert!(some_quad_has(&|b| one.blocked[b] == dof::X | dof::RZ));
            assert!(some_quad_has(&|b| one.force[b] == Vec3::zeros()));
            let mut want = Vec::new();
            for k in 0..n {
                let (m, i, a, bl, f, t) = (
                    one.mass[k],
                    one.inertia[k],
                    one.aspherical[k],
                    one.blocked[k],
                    one.force[k],
                    one.torque[k],
                );
                want.push(advance_body(
                    &s,
                    m,
                    &i,
                    a,
                    bl,
                    &f,
                    &t,
                    &mut one.pos[k],
                    &mut one.vel[k],
                    &mut one.omega[k],
                    &mut one.ang_mom[k],
                    &mut one.ori[k],
                ));
            }
            // The spherical bodies' turn is the one made before it was cut in parts: the
            // rotation by |ω|dt about ω from nalgebra, times the orientation, to the bit.
            let start = mixed_bodies(n);
            for k in (0..n).filter(|&k| !one.aspherical[k]) {
                let w = one.omega[k];
                let turned = if w.norm() > 0.0 {
                    let axis = nalgebra::Unit::new_unchecked(w / w.norm());
                    Quat::from_axis_angle(&axis, w.norm() * s.dt) * start.ori[k]
                } else {
                    start.ori[k]
                };
                let q = |q: &Quat| q.coords.map(f64::to_bits);
                assert_eq!(q(&one.ori[k]), q(&turned), "turn of spherical body {k}");
            }
            // Both copies of the groups' code: for any processor, and for AVX where it has it.
            for (threads, wide) in [(1, false), (2, false), (1, avx()), (2, avx())] {
                let pool = pool(threads);
                let mut all = mixed_bodies(n);
                let mut ke = Vec::new();
                pool.install(|| advance_all_with(&s, &mut all, &mut ke, wide));
                for k in 0..n {
                    let bits = |v: &Vec3| v.map(f64::to_bits);
                    assert_eq!(bits(&all.pos[k]), bits(&one.pos[k]), "pos of body {k}");
                    assert_eq!(bits(&all.vel[k]), bits(&one.vel[k]), "vel of body {k}");
                    assert_eq!(bits(&all.omega[k]), bits(&one.omega[k]), "omega of {k}");
                    assert_eq!(bits(&all.ang_mom[k]), bits(&one.ang_mom[k]), "L of {k}");
                    let q = |q: &Quat| q.coords.map(f64::to_bits);
                    assert_eq!(q(&all.ori[k]), q(&one.ori[k]), "orientation of body {k}");
                    assert_eq!(
                        ke[k].translational.to_bits(),
                        want[k].translational.to_bits()
                    );
                    assert_eq!(ke[k].rotational.to_bits(), want[k].rotational.to_bits());
                }
            }
        }
    }

    /// Without the spheres' turn, every variable but a spherical body's orientation is the
    /// same bit for bit (its orientation feeds nothing back), that orientation stays as it was,
    /// and the clumps still turn: over 50 steps of bodies pushed by forces and moments, on 1
    /// and 2 threads, grouped and body by body.
    #[test]
    fn without_the_spheres_turn_only_their_orientation_differs() {
        let with = Settings {
            dt: 1e-4,
            gravity: Vec3::new(0.0, 0.0, -9.81),
            damping: 0.7,
            rotation: RotationScheme::Fincham,
            turn_spheres: true,
        };
        let without = Settings {
            turn_spheres: false,
            ..with
        };
        let n = 3 * GROUP + 5;
        let start = mixed_bodies(n);
        let mut on = mixed_bodies(n);
        let mut ke_on = Vec::new();
        for _ in 0..50 {
            advance_all(&with, &mut on, &mut ke_on);
        }
        let spheres_turned = (0..n)
            .filter(|&k| !on.aspherical[k] && on.ori[k] != start.ori[k])
            .count();
        assert!(
            spheres_turned > 0,
            "the bodies must spin for the test to mean anything"
        );
        let bits = |v: &Vec3| v.map(f64::to_bits);
        let q = |q: &Quat| q.coords.map(f64::to_bits);
        for threads in [1, 2] {
            let pool = pool(threads);
            let mut off = mixed_bodies(n);
            let mut ke = Vec::new();
            pool.install(|| {
                for _ in 0..50 {
                    advance_all(&without, &mut off, &mut ke);
                }
            });
            // The same 50 steps body by body.
            let mut single = mixed_bodies(n);
            for k in 0..n {
                for _ in 0..50 {
                    advance_body(
                        &without,
                        single.mass[k],
                        &single.inertia[k],
                        single.aspherical[k],
                        single.blocked[k],
                        &single.force[k],
                        &single.torque[k],
                        &mut single.pos[k],
                        &mut single.vel[k],
                        &mut single.omega[k],
                        &mut single.ang_mom[k],
                        &mut single.ori[k],
                    );
                }
            }
            for b in [&off, &single] {
                for k in 0..n {
                    assert_eq!(bits(&b.pos[k]), bits(&on.pos[k]), "pos of body {k}");
                    assert_eq!(bits(&b.vel[k]), bits(&on.vel[k]), "vel of body {k}");
                    assert_eq!(bits(&b.omega[k]), bits(&on.omega[k]), "omega of {k}");
                    assert_eq!(bits(&b.ang_mom[k]), bits(&on.ang_mom[k]), "L of {k}");
                    let want = if on.aspherical[k] {
                        on.ori[k]
                    } else {
                        start.ori[k]
                    };
                    assert_eq!(q(&b.ori[k]), q(&want), "orientation of body {k}");
                }
            }
            for (a, b) in ke.iter().zip(&ke_on) {
                assert_eq!(a.translational.to_bits(), b.translational.to_bits());
                assert_eq!(a.rotational.to_bits(), b.rotational.to_bits());
            }
        }
    }
}
