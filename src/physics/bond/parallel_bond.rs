//! Linear parallel bond (PFC "linearpbond"), paper eqs. (6)–(8), between neighbouring spheres of
//! one fibre. Incremental: forces and moments start at zero when the bond is made (so a fibre at
//! rest carries no bond force whatever the overlap of its spheres) and are rotated with the bond.
//!
//! With `A' = π·R̄²`, `I = π·R̄⁴/4`, `J = π·R̄⁴/2`, `R̄ = λ̄·min(r1, r2)`, each step
//! - normal: `F̄n += k̄n·A'·Δδn` with `Δδn = (v_rel·n)·dt` (separation positive, so `F̄n > 0` is tension);
//! - shear: `F̄s += k̄s·A'·Δδs` with `Δδs = v_rel,t·dt`;
//! - bending: `M̄b += k̄n·I·Δθb`, twist: `M̄t += k̄s·J·Δθt`, with `Δθ = (ω2 − ω1)·dt` split into its
//!   twist part along `n` and the bending rest;
//!
//! where `v_rel` is the velocity of sphere 2 relative to sphere 1 at the bond centre `c` (the point
//! `x1 + (r1 − δ/2)·n`, as for a contact). Before the increment, `F̄s` and `M̄b` are rotated into the
//! new bond plane by the same small-rotation update as the contact shear spring. The force on
//! sphere 1 is `F̄n·n + F̄s`, the moment on sphere 1 about `c` is `M̄b + M̄t·n`; sphere 2 gets the
//! opposite force and moment. Tension and compression are both carried. Breakage, when enabled,
//! happens when the maximum normal stress `σ = F̄n/A' + |M̄b|·R̄/I` exceeds the tensile strength or
//! the shear stress `τ = |F̄s|/A' + |M̄t|·R̄/J` exceeds the cohesion (PFC's criteria); off by default,
//! as in the paper (strengths 1e194 MPa).

use crate::engine::Vec3;
use serde::{Deserialize, Serialize};

/// How the ordinary linear contact acts between two *bonded* spheres.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LinearPart {
    /// PFC's linearpbond: the linear spring acts on the overlap beyond the overlap the spheres had
    /// when bonded (its reference), in compression only. At rest and in tension it exerts nothing.
    #[default]
    Compression,
    /// The linear spring acts on the change of overlap from the reference in tension too, so the
    /// fibre's axial stiffness is bond plus contact (about twice the bond alone for Table 1).
    Bilateral,
    /// No linear contact between bonded spheres: the bond alone.
    None,
}

impl LinearPart {
    /// How the linear contact between two bonded spheres acts, given the overlap they had when
    /// bonded: `None` when it does not act at all, else `(reference overlap, may pull)`; the
    /// contact then works on `overlap − reference`.
    pub fn contact_terms(self, reference: f64) -> Option<(f64, bool)> {
        match self {
            LinearPart::None => None,
            LinearPart::Compression => Some((reference, false)),
            LinearPart::Bilateral => Some((reference, true)),
        }
    }
}

/// Parameters of the bond law.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BondParams {
    /// Normal stiffness per area, N/m³ (Table 1: 9e8).
    pub kn_bar: f64,
    /// Shear stiffness per area, N/m³ (Table 1: 9e8).
    pub ks_bar: f64,
    /// Radius multiplier λ̄ (Table 1 model: 1).
    #[serde(default = "one")]
    pub radius_multiplier: f64,
    /// Tensile strength (Pa); `None` = unbreakable.
    #[serde(default)]
    pub tensile_strength: Option<f64>,
    /// Cohesion (Pa); `None` = unbreakable.
    #[serde(default)]
    pub cohesion: Option<f64>,
    /// How the linear contact acts between bonded spheres.
    #[serde(default)]
    pub linear_part: LinearPart,
}

fn one() -> f64 {
    1.0
}

impl Default for BondParams {
    fn default() -> Self {
        BondParams {
            kn_bar: 9e8,
            ks_bar: 9e8,
            radius_multiplier: 1.0,
            tensile_strength: None,
            cohesion: None,
            linear_part: LinearPart::Compression,
        }
    }
}

/// Geometry of one bond's cross-section.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Serialize, serde::Deserialize)]
pub struct Section {
    pub radius: f64,
    pub area: f64,
    pub i: f64,
    pub j: f64,
}

impl Section {
    pub fn new(p: &BondParams, r1: f64, r2: f64) -> Self {
        let rb = p.radius_multiplier * r1.min(r2);
        let pi = std::f64::consts::PI;
        Section {
            radius: rb,
            area: pi * rb * rb,
            i: pi * rb.powi(4) / 4.0,
            j: pi * rb.powi(4) / 2.0,
        }
    }
}

/// State of one bond.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BondState {
    pub intact: bool,
    /// True until the bond's first step: the velocities then still belong to the step before
    /// the bond existed, so no increment is taken (the bond starts at zero force).
    pub fresh: bool,
    pub section: Section,
    /// Overlap `r1 + r2 − d` when the bond was made: the reference of the linear part.
    pub reference_overlap: f64,
    /// Normal force (tension positive).
    pub f_n: f64,
    /// Shear force on sphere 1.
    pub f_s: Vec3,
    /// Bending moment on sphere 1.
    pub m_b: Vec3,
    /// Twisting moment on sphere 1 (along `n`).
    pub m_t: f64,
    /// Bond axis at the previous step.
    pub normal: Vec3,
}

/// Kinematics of a bond at this step (same conventions as a contact).
#[derive(Debug, Clone, Copy)]
pub struct BondKinematics {
    pub normal: Vec3,
    pub rel_vel: Vec3,
    pub omega1: Vec3,
    pub omega2: Vec3,
}

/// Force and moment on sphere 1 (sphere 2 gets the opposite), and the elastic energy.
#[derive(Debug, Clone, Copy, Default)]
pub struct BondForce {
    pub force: Vec3,
    pub moment: Vec3,
    pub energy: f64,
}

/// One step of an intact bond; returns `None` when it breaks now.
#[inline]
pub fn update(p: &BondParams, b: &mut BondState, k: &BondKinematics, dt: f64) -> Option<BondForce> {
    let n = k.normal;
    // Rotate the vector quantities with the bond (small-rotation update, as for contacts).
    let orth = b.normal.cross(&n);
    let twist = b.normal * (dt * 0.5 * b.normal.dot(&(k.omega1 + k.omega2)));
    for v in [&mut b.f_s, &mut b.m_b] {
        *v -= v.cross(&orth);
        *v -= v.cross(&twist);
        // Keep them in the bond plane (the small-rotation update leaves an O(θ²) normal part).
        *v -= n * n.dot(v);
    }
    b.normal = n;
    let s = b.section;
    if b.fresh {
        b.fresh = false;
        return Some(BondForce::default());
    }
    let vn = k.rel_vel.dot(&n);
    let vt = k.rel_vel - n * vn;
    b.f_n += p.kn_bar * s.area * vn * dt;
    b.f_s += vt * (p.ks_bar * s.area * dt);
    let dtheta = (k.omega2 - k.omega1) * dt;
    let dt_t = n.dot(&dtheta);
    let dt_b = dtheta - n * dt_t;
    b.m_b += dt_b * (p.kn_bar * s.i);
    b.m_t += p.ks_bar * s.j * dt_t;
    if p.tensile_strength.is_some() || p.cohesion.is_some() {
        let sigma = b.f_n / s.area + b.m_b.norm() * s.radius / s.i;
        let tau = b.f_s.norm() / s.area + b.m_t.abs() * s.radius / s.j;
        if p.tensile_strength.is_some_and(|t| sigma > t) || p.cohesion.is_some_and(|c| tau > c) {
            b.intact = false;
            return None;
        }
    }
    let kn = p.kn_bar * s.area;
    let ks = p.ks_bar * s.area;
    let energy = 0.5 * b.f_n * b.f_n / kn
        + 0.5 * b.f_s.norm_squared() / ks
        + 0.5 * b.m_b.norm_squared() / (p.kn_bar * s.i)
        + 0.5 * b.m_t * b.m_t / (p.ks_bar * s.j);
    Some(BondForce {
        force: n * b.f_n + b.f_s,
        moment: b.m_b + n * b.m_t,
        energy,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn section_of_half_millimetre_spheres() {
        // The fibre issue's figure: k̄n·A' ≈ 707 N/m for 0.5 mm spheres.
        let s = Section::new(&BondParams::default(), 0.5e-3, 0.5e-3);
        assert!((9e8 * s.area - 706.858).abs() < 1e-3);
        assert!((s.j - 2.0 * s.i).abs() < 1e-30);
    }

    #[test]
    fn pure_stretch_gives_tension() {
        let p = BondParams::default();
        let mut b = BondState {
            intact: true,
            section: Section::new(&p, 0.5e-3, 0.5e-3),
            normal: Vec3::x(),
            ..Default::default()
        };
        let k = BondKinematics {
            normal: Vec3::x(),
            rel_vel: Vec3::new(1e-3, 0.0, 0.0),
            omega1: Vec3::zeros(),
            omega2: Vec3::zeros(),
        };
        let f = update(&p, &mut b, &k, 1e-3).unwrap();
        // Δδn = 1e-6 m: F = k̄n A' Δδn pulls sphere 1 towards sphere 2 (+x).
        assert!((f.force.x - 706.858e-6).abs() < 1e-9);
        assert!(b.f_n > 0.0);
    }

    #[test]
    fn breaks_above_strength() {
        let p = BondParams {
            tensile_strength: Some(1e3),
            ..Default::default()
        };
        let mut b = BondState {
            intact: true,
            section: Section::new(&p, 0.5e-3, 0.5e-3),
            normal: Vec3::x(),
            ..Default::default()
        };
        let k = BondKinematics {
            normal: Vec3::x(),
            rel_vel: Vec3::new(1.0, 0.0, 0.0),
            omega1: Vec3::zeros(),
            omega2: Vec3::zeros(),
        };
        // σ = k̄n Δδ = 9e8 · 1e-3 = 9e5 Pa > 1e3 Pa.
        assert!(update(&p, &mut b, &k, 1e-3).is_none());
        assert!(!b.intact);
    }
}
