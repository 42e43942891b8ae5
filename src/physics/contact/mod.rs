//! Contact between two spheres of different bodies, or a sphere and a wall.
//!
//! Conventions: the unit normal `n` points from sphere 1 to sphere 2 (or from the sphere to the
//! wall); `overlap δ = r1 + r2 − |x2 − x1|`; the force returned acts on sphere 1, the opposite on
//! sphere 2. Contact point `c = x1 + (r1 − δ/2)·n` (YADE's ScGeom).

pub mod normal_linear;
pub mod rolling_rrlinear;
pub mod tangential_coulomb;

use crate::engine::Vec3;
use serde::{Deserialize, Serialize};

pub use normal_linear::StiffnessRule;
pub use rolling_rrlinear::Rolling;

/// Normal slot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Normal {
    /// `kn` from a modulus `E*` by a stiffness rule (see [`normal_linear`]).
    Linear {
        #[serde(deserialize_with = "crate::units::with::pressure")]
        e_star: f64,
        #[serde(default)]
        rule: StiffnessRule,
    },
    /// A prescribed constant `kn` in N/m (LIGGGHTS `hooke/stiffness`).
    LinearFixed {
        #[serde(deserialize_with = "crate::units::with::stiffness")]
        kn: f64,
    },
}

/// Tangential slot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Tangential {
    /// Incremental linear shear spring `ks = kn/κ` capped by Coulomb friction `μ·Fn`.
    Coulomb { kappa: f64, mu: f64 },
}

/// The contact law of one pair of materials.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairLaw {
    pub normal: Normal,
    pub tangential: Tangential,
    /// Rolling resistance; `None` (the paper's main model) for `M_c = 0`.
    pub rolling: Option<Rolling>,
}

/// Parameters of one contact, fixed when it forms.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactParams {
    pub kn: f64,
    pub ks: f64,
    pub mu: f64,
}

/// State carried by a contact from step to step.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct History {
    /// True while the spheres overlap.
    pub active: bool,
    pub params: ContactParams,
    /// Elastic shear force (acting on sphere 2 with the YADE sign: the force on sphere 1 is `−shear`).
    pub shear: Vec3,
    /// Normal at the previous step, to rotate `shear` into the new tangent plane.
    pub normal: Vec3,
    /// For two spheres joined by a fibre bond: the overlap when bonded and how the linear part
    /// acts (see [`crate::physics::bond::parallel_bond::LinearPart`]); `None` for ordinary pairs.
    pub bond: Option<(f64, crate::physics::bond::parallel_bond::LinearPart)>,
    /// Rolling moment acting on sphere 2 (zero unless the law has rolling resistance).
    pub rolling: Vec3,
}

impl PairLaw {
    /// Parameters for a new contact between radii `r1`, `r2` (`r2 = None` for a wall).
    pub fn birth(&self, r1: f64, r2: Option<f64>) -> ContactParams {
        let kn = match self.normal {
            Normal::Linear { e_star, rule } => normal_linear::stiffness(rule, e_star, r1, r2),
            Normal::LinearFixed { kn } => kn,
        };
        let (ks, mu) = match self.tangential {
            Tangential::Coulomb { kappa, mu } => (kn / kappa, mu),
        };
        ContactParams { kn, ks, mu }
    }

    /// The largest normal stiffness this law gives for spheres of radius up to `r_max`
    /// (used to derive the critical time step).
    pub fn max_stiffness(&self, r_min: f64, r_max: f64) -> f64 {
        let cand = [
            self.birth(r_max, Some(r_max)).kn,
            self.birth(r_max, Some(r_min)).kn,
            self.birth(r_max, None).kn,
            self.birth(r_min, None).kn,
        ];
        cand.into_iter().fold(0.0, f64::max)
    }
}

/// Kinematics of a contact at this step.
#[derive(Debug, Clone, Copy)]
pub struct Geometry {
    pub normal: Vec3,
    pub overlap: f64,
    /// Relative velocity of body 2 with respect to body 1 at the contact point.
    pub rel_vel: Vec3,
    /// Sum of the two angular velocities (for the twist part of the spring rotation).
    pub omega_sum: Vec3,
    /// Angular velocity of body 2 relative to body 1 (rolling resistance).
    pub rel_omega: Vec3,
    /// The normal spring may pull (the bilateral linear part inside a fibre); otherwise no tension.
    pub tension: bool,
}

/// What a contact exerts this step.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactForce {
    /// Total force on sphere 1 (normal + shear).
    pub force: Vec3,
    /// Normal force, compression positive (negative only for a bilateral linear part in a fibre).
    pub fn_mag: f64,
    /// Elastic energy stored in the contact springs.
    pub energy: f64,
    /// Couple on sphere 1 besides the moment of `force` (rolling resistance; sphere 2 gets the
    /// opposite).
    pub moment: Vec3,
}

/// Updates a contact's history and returns its force. Call only while `g.overlap > 0`.
///
/// Order of operations as in YADE's `Law2_ScGeom_FrictPhys_CundallStrack`: the shear force is
/// first rotated with the contact (the small-rotation update of ScGeom, `Fs −= Fs × (n_old × n)`,
/// then `Fs −= Fs × (½dt (ω1+ω2)·n) n`), then incremented by `−ks·v_t·dt`, then capped.
#[inline]
pub fn update(
    law: &PairLaw,
    h: &mut History,
    g: &Geometry,
    dt: f64,
    r1: f64,
    r2: Option<f64>,
) -> ContactForce {
    if !h.active {
        h.active = true;
        h.params = law.birth(r1, r2);
        h.shear = Vec3::zeros();
        h.rolling = Vec3::zeros();
    } else {
        let orth = h.normal.cross(&g.normal);
        let twist = h.normal * (dt * 0.5 * h.normal.dot(&g.omega_sum));
        h.shear -= h.shear.cross(&orth);
        h.shear -= h.shear.cross(&twist);
        if law.rolling.is_some() {
            h.rolling -= h.rolling.cross(&orth);
            h.rolling -= h.rolling.cross(&twist);
        }
    }
    h.normal = g.normal;
    let fn_signed = if g.tension {
        h.params.kn * g.overlap
    } else {
        normal_linear::force(h.params.kn, g.overlap)
    };
    let fn_mag = fn_signed.abs();
    let vt = g.rel_vel - g.normal * g.normal.dot(&g.rel_vel);
    match law.tangential {
        Tangential::Coulomb { .. } => {
            tangential_coulomb::update(&mut h.shear, &vt, h.params.ks, h.params.mu, fn_mag, dt)
        }
    }
    let mut energy = 0.5 * fn_signed * g.overlap
        + if h.params.ks > 0.0 {
            0.5 * h.shear.norm_squared() / h.params.ks
        } else {
            0.0
        };
    let mut moment = Vec3::zeros();
    if let Some(Rolling::Rrlinear { mu_r }) = law.rolling {
        let rbar = rolling_rrlinear::effective_radius(r1, r2);
        energy += rolling_rrlinear::update(
            &mut h.rolling,
            &g.rel_omega,
            &g.normal,
            rolling_rrlinear::stiffness(h.params.ks, rbar),
            rolling_rrlinear::limit(mu_r, rbar, fn_signed),
            dt,
        );
        moment = -h.rolling;
    }
    ContactForce {
        force: -(g.normal * fn_signed + h.shear),
        fn_mag: fn_signed,
        energy,
        moment,
    }
}
