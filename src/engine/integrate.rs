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
        let angle = omega.norm();
        if angle > 0.0 {
            let axis = nalgebra::Unit::new_unchecked(*omega / angle);
            *ori = Quat::from_axis_angle(&axis, angle * dt) * *ori;
        }
        *ang_mom = inertia.component_mul(omega);
    } else if blocked & (dof::RX | dof::RY | dof::RZ) != (dof::RX | dof::RY | dof::RZ) {
        let mut t = *torque;
        damping_local::damp_torque(s.damping, omega, &mut t);
        let q = *ori.quaternion();
        let a_glob_to_loc = ori.inverse();
        let l_n = *ang_mom + t * (0.5 * dt);
        let l_b_n = a_glob_to_loc.transform_vector(&l_n);
        let w_b_n = l_b_n.component_div(inertia);
        ke.rotational = 0.5 * l_b_n.dot(&w_b_n);
        let q_half = q + dot_q(&w_b_n, &q) * (0.5 * dt);
        *ang_mom += t * dt;
        let l_b_half = match s.rotation {
            RotationScheme::Fincham => {
                Quat::from_quaternion(q_half).inverse_transform_vector(ang_mom)
            }
            RotationScheme::Yade => a_glob_to_loc.transform_vector(ang_mom),
        };
        let w_b_half = l_b_half.component_div(inertia);
        let q_new = q + dot_q(&w_b_half, &q_half) * dt;
        *ori = Quat::from_quaternion(q_new);
        *omega = ori.transform_vector(&w_b_half);
    }
    ke
}

/// Advances all bodies (parallel over bodies; each body's update is independent, so the result
/// does not depend on the thread count). Returns nothing; kinetic energies go to `ke`.
pub fn advance_all(s: &Settings, b: &mut Bodies, ke: &mut Vec<KineticEnergy>) {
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
        pos.par_iter_mut(),
        vel.par_iter_mut(),
        omega.par_iter_mut(),
        ang_mom.par_iter_mut(),
        ori.par_iter_mut(),
        ke.par_iter_mut(),
    )
        .into_par_iter()
        .with_min_len(super::grain::BODIES)
        .enumerate()
        .for_each(|(k, (p, v, w, l, q, e))| {
            *e = advance_body(
                s,
                mass[k],
                &inertia[k],
                aspherical[k],
                blocked[k],
                &force[k],
                &torque[k],
                p,
                v,
                w,
                l,
                q,
            );
        });
}
