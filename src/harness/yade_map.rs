//! How our contact laws map onto YADE's `Ip2_FrictMat_FrictMat_FrictPhys` (the one place this
//! mapping lives; see `/work/shared/YADE.md` §1, "Method A").
//!
//! YADE fixes the contact stiffnesses when the interaction is created, in the same step in which
//! the contact first acts, from the two materials' `young` `E`, `poisson` `ν` and the contact
//! radii `R1`, `R2`:
//!
//! ```text
//! kn = 2·E1·R1·E2·R2/(E1·R1 + E2·R2),   ks = 2·E1·R1·ν1·E2·R2·ν2/(E1·R1·ν1 + E2·R2·ν2),
//! μ  = tan(φ),  φ = MatchMaker value of the material pair (here: always given explicitly).
//! ```
//!
//! Sphere–sphere contacts have `R1 = r1`, `R2 = r2`. Planes are YADE **facets** (one large
//! triangle per plane, see [`FACET_INRADIUS`]), whose geometry functor
//! `Ig2_Facet_Sphere_ScGeom` sets `R1 = 2r` (facet) and `R2 = r` (sphere) and puts the contact
//! point in the middle of the overlap, as we do. (YADE's `Wall` puts it on the wall surface, so
//! the relative velocity uses the arm `r − δ` while the torque uses `r − δ/2`: an `O(δ/r)`
//! difference in the tangential kinematics that facets avoid.)
//!
//! Overwriting `i.phys.kn` after creation would miss the first contact step, so the stiffness is
//! produced by the material parameters themselves ("Method A"): every contact law of the case must
//! be proportional to YADE's radius dependence, i.e. our per-pair **equivalent modulus**
//!
//! ```text
//! sphere–sphere: E_eq = kn(r1, r2)·(r1 + r2)/(2·r1·r2)   (our rule "yade": E_eq = E*)
//! sphere–plane:  E_eq = kn(r)/r                          (our rule "yade": E_eq = E*)
//! ```
//!
//! must not depend on the radii present (checked at the extreme radii of each material; rule
//! "pfc" and `linear_fixed` pass only for one radius per material). Then, with `κ = kn/ks`:
//!
//! - sphere material `a`: `E_a = E_eq(a, a)`, `ν_a = 1/κ_aa`; two sphere materials that meet need
//!   `E_eq(a, b) = E_a = E_b` and `κ_ab = κ_a = κ_b`;
//! - plane (facet) `w` against sphere material `a`: solving the formulas above with `R1 = 2r`,
//!   `R2 = r` for the facet's parameters, with `E* = E_eq(a, w)` and `T = E*/κ_aw`:
//!   `E_w = E*·E_a/(4E_a − 2E*)` (needs `E* < 2E_a`) and
//!   `E_w·ν_w = T·X/(4X − 2T)` with `X = E_a·ν_a` (needs `T < 2X`);
//! - friction angles `φ = atan(μ)` per material pair through `MatchMaker`, so no ordering of the
//!   coefficients is needed.
//!
//! [`YadeMapping::check`] emulates the two formulas with the mapped values and compares them with
//! our law at the extreme radii: the relative mismatch is round-off (≤ 1e-12 is required).

use crate::engine::wall::{WallMotion, WallShape};
use crate::engine::world::World;
use crate::engine::Vec3;
use crate::physics::contact::{PairLaw, Tangential};
use serde::Serialize;

/// Inscribed radius of the triangle standing in for an infinite plane, m. The particles of a
/// case stay within a few centimetres of the projection of their centroid, so the contact is
/// always with the facet's face, never an edge.
pub const FACET_INRADIUS: f64 = 1.0;

/// Why a case cannot be mapped exactly onto YADE.
#[derive(Debug, thiserror::Error)]
#[error("cannot map the case onto YADE exactly (Method A): {0}")]
pub struct MapError(pub String);

/// One YADE `FrictMat`.
#[derive(Debug, Clone, Serialize)]
pub struct YadeMaterial {
    /// Our material name, or `wall:<name>` for a plane.
    pub name: String,
    pub young: f64,
    pub poisson: f64,
    pub density: f64,
}

/// One plane as a YADE facet.
#[derive(Debug, Clone, Serialize)]
pub struct YadeFacet {
    /// Our wall index.
    pub wall: usize,
    /// Index into [`YadeMapping::materials`].
    pub material: usize,
    /// Triangle vertices (global), counter-clockwise seen from the side the normal points to.
    pub vertices: [[f64; 3]; 3],
    /// Prescribed velocity (zero for a fixed wall).
    pub velocity: [f64; 3],
}

/// The YADE side of a case: materials, the friction angle of every material pair, facets.
#[derive(Debug, Clone, Serialize)]
pub struct YadeMapping {
    pub materials: Vec<YadeMaterial>,
    /// Index into `materials` of each of our materials used by spheres (`None`: unused).
    pub sphere_material: Vec<Option<usize>>,
    /// `(material i, material j, φ_ij)` for `MatchMaker(matches=...)`, radians.
    pub friction_angles: Vec<(usize, usize, f64)>,
    pub facets: Vec<YadeFacet>,
}

/// Equivalent modulus of a sphere–sphere law at radii `r1`, `r2`.
fn e_eq_ss(law: &PairLaw, r1: f64, r2: f64) -> f64 {
    law.birth(r1, Some(r2)).kn * (r1 + r2) / (2.0 * r1 * r2)
}

/// Equivalent modulus of a sphere–wall law at radius `r`.
fn e_eq_sw(law: &PairLaw, r: f64) -> f64 {
    law.birth(r, None).kn / r
}

fn kappa_mu(law: &PairLaw) -> (f64, f64) {
    match law.tangential {
        Tangential::Coulomb { kappa, mu } => (kappa, mu),
    }
}

fn rel(a: f64, b: f64) -> f64 {
    if a == b {
        0.0
    } else {
        (a - b).abs() / a.abs().max(b.abs())
    }
}

const SAME: f64 = 1e-12;

/// Smallest and largest radius of the spheres of each material (`None`: no sphere).
fn radius_range(world: &World) -> Vec<Option<(f64, f64)>> {
    let sp = &world.state.spheres;
    let mut out: Vec<Option<(f64, f64)>> = vec![None; world.materials.len()];
    for (&m, &r) in sp.material.iter().zip(&sp.radius) {
        let e = &mut out[m as usize];
        *e = Some(match *e {
            None => (r, r),
            Some((lo, hi)) => (lo.min(r), hi.max(r)),
        });
    }
    out
}

/// Unit vectors spanning the plane with normal `n`: exact axes for an axis-aligned normal.
pub fn plane_basis(n: &Vec3) -> (Vec3, Vec3) {
    let helper = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let t1 = n.cross(&helper).normalize();
    let t2 = n.cross(&t1);
    (t1, t2)
}

impl YadeMapping {
    /// Maps `world` (its materials, sphere radii and walls) onto YADE, or explains why not.
    pub fn new(world: &World) -> Result<Self, MapError> {
        let mats = &world.materials;
        let ranges = radius_range(world);
        let used: Vec<usize> = (0..mats.len()).filter(|&m| ranges[m].is_some()).collect();
        let law = |a: usize, b: usize| -> Result<&PairLaw, MapError> {
            mats.law(a as u16, b as u16).ok_or_else(|| {
                MapError(format!(
                    "no contact law between '{}' and '{}'",
                    mats.names[a], mats.names[b]
                ))
            })
        };
        // Equivalent modulus of a sphere–sphere pair, constant over the radii present.
        let ss_modulus = |a: usize, b: usize| -> Result<f64, MapError> {
            let l = law(a, b)?;
            let (alo, ahi) = ranges[a].expect("used");
            let (blo, bhi) = ranges[b].expect("used");
            let e = e_eq_ss(l, alo, blo);
            for (r1, r2) in [(alo, bhi), (ahi, blo), (ahi, bhi)] {
                let e2 = e_eq_ss(l, r1, r2);
                if rel(e, e2) > SAME {
                    return Err(MapError(format!(
                        "the '{}'–'{}' stiffness is not proportional to 2·r1·r2/(r1 + r2) over the radii present ({alo:e}–{ahi:e} m and {blo:e}–{bhi:e} m): use rule = \"yade\"",
                        mats.names[a], mats.names[b]
                    )));
                }
            }
            Ok(e)
        };
        let mut materials = Vec::new();
        let mut sphere_material = vec![None; mats.len()];
        let mut e_nu = vec![(0.0, 0.0); mats.len()];
        for &a in &used {
            let e = ss_modulus(a, a)?;
            let (kappa, _) = kappa_mu(law(a, a)?);
            e_nu[a] = (e, 1.0 / kappa);
            sphere_material[a] = Some(materials.len());
            materials.push(YadeMaterial {
                name: mats.names[a].clone(),
                young: e,
                poisson: 1.0 / kappa,
                density: mats.density[a],
            });
        }
        let mut friction_angles = Vec::new();
        for (ia, &a) in used.iter().enumerate() {
            for &b in &used[ia..] {
                let l = law(a, b)?;
                let e = ss_modulus(a, b)?;
                let (kappa, mu) = kappa_mu(l);
                if a != b
                    && (rel(e, e_nu[a].0) > SAME
                        || rel(e, e_nu[b].0) > SAME
                        || rel(1.0 / kappa, e_nu[a].1) > SAME
                        || rel(1.0 / kappa, e_nu[b].1) > SAME)
                {
                    return Err(MapError(format!(
                        "materials '{}' and '{}' meet, so YADE needs the same E* and κ for their own pairs and for the mixed pair",
                        mats.names[a], mats.names[b]
                    )));
                }
                friction_angles.push((
                    sphere_material[a].expect("set"),
                    sphere_material[b].expect("set"),
                    mu.atan(),
                ));
            }
        }
        // Planes as facets.
        let centroid = {
            let b = &world.state.bodies;
            b.pos.iter().fold(Vec3::zeros(), |s, p| s + p) / b.len().max(1) as f64
        };
        let mut facets = Vec::new();
        for (k, w) in world.walls.iter().enumerate() {
            let WallShape::Plane { point, normal } = &w.shape else {
                return Err(MapError(format!(
                    "wall '{}' is a cylinder; only planes are mapped",
                    w.name
                )));
            };
            let velocity = match &w.motion {
                WallMotion::Fixed => Vec3::zeros(),
                WallMotion::Velocity(v) => *v,
                WallMotion::Servo { .. } => {
                    return Err(MapError(format!(
                        "wall '{}' is servo-controlled; only fixed and prescribed-velocity walls are mapped",
                        w.name
                    )))
                }
            };
            let mut young: Option<f64> = None;
            let mut young_nu: Option<f64> = None;
            let mi = materials.len();
            for &a in &used {
                let l = law(a, w.material as usize)?;
                let (lo, hi) = ranges[a].expect("used");
                let es = e_eq_sw(l, lo);
                if rel(es, e_eq_sw(l, hi)) > SAME {
                    return Err(MapError(format!(
                        "the '{}'–wall '{}' stiffness is not proportional to r over the radii present: use rule = \"yade\"",
                        mats.names[a], w.name
                    )));
                }
                let (kappa, mu) = kappa_mu(l);
                let (ea, nua) = e_nu[a];
                let t = es / kappa;
                let x = ea * nua;
                if es >= 2.0 * ea || t >= 2.0 * x {
                    return Err(MapError(format!(
                        "the '{}'–wall '{}' stiffness needs E* < 2·E_sphere and E*/κ < 2·E_sphere·ν_sphere for a facet",
                        mats.names[a], w.name
                    )));
                }
                let ew = es * ea / (4.0 * ea - 2.0 * es);
                let ewnu = t * x / (4.0 * x - 2.0 * t);
                if young.is_some_and(|y| rel(y, ew) > SAME)
                    || young_nu.is_some_and(|y| rel(y, ewnu) > SAME)
                {
                    return Err(MapError(format!(
                        "wall '{}' meets several sphere materials that need different facet moduli",
                        w.name
                    )));
                }
                young = Some(ew);
                young_nu = Some(ewnu);
                friction_angles.push((sphere_material[a].expect("set"), mi, mu.atan()));
            }
            let (Some(ew), Some(ewnu)) = (young, young_nu) else {
                continue;
            };
            materials.push(YadeMaterial {
                name: format!("wall:{}", w.name),
                young: ew,
                poisson: ewnu / ew,
                density: mats.density[w.material as usize],
            });
            // Equilateral triangle centred on the projection of the centroid.
            let c = centroid - normal * (centroid - point).dot(normal);
            let (t1, t2) = plane_basis(normal);
            let rc = 2.0 * FACET_INRADIUS;
            let v = |ang: f64| {
                let p = c + (t1 * ang.cos() + t2 * ang.sin()) * rc;
                [p.x, p.y, p.z]
            };
            let deg = std::f64::consts::PI / 180.0;
            facets.push(YadeFacet {
                wall: k,
                material: mi,
                vertices: [v(90.0 * deg), v(210.0 * deg), v(330.0 * deg)],
                velocity: [velocity.x, velocity.y, velocity.z],
            });
        }
        let m = YadeMapping {
            materials,
            sphere_material,
            friction_angles,
            facets,
        };
        m.check(world)?;
        Ok(m)
    }

    /// Emulates YADE's Ip2 with the mapped parameters at the extreme radii of every pair and
    /// compares `kn`, `ks` with our law (relative mismatch ≤ 1e-12, i.e. round-off).
    pub fn check(&self, world: &World) -> Result<f64, MapError> {
        let ip2 = |e1: f64, r1: f64, n1: f64, e2: f64, r2: f64, n2: f64| {
            (
                2.0 * e1 * r1 * e2 * r2 / (e1 * r1 + e2 * r2),
                2.0 * e1 * r1 * n1 * e2 * r2 * n2 / (e1 * r1 * n1 + e2 * r2 * n2),
            )
        };
        let ranges = radius_range(world);
        let mats = &world.materials;
        let mut worst: f64 = 0.0;
        let mut test = |ours: (f64, f64), yade: (f64, f64), what: &str| -> Result<(), MapError> {
            let d = rel(ours.0, yade.0).max(rel(ours.1, yade.1));
            worst = worst.max(d);
            if d > SAME {
                return Err(MapError(format!(
                    "{what}: YADE would give kn = {:e}, ks = {:e}, ours kn = {:e}, ks = {:e}",
                    yade.0, yade.1, ours.0, ours.1
                )));
            }
            Ok(())
        };
        for a in 0..mats.len() {
            let (Some((alo, ahi)), Some(ya)) = (ranges[a], self.sphere_material[a]) else {
                continue;
            };
            let ma = &self.materials[ya];
            for (b, (range_b, yade_b)) in ranges.iter().zip(&self.sphere_material).enumerate() {
                let (Some((blo, bhi)), Some(yb)) = (*range_b, *yade_b) else {
                    continue;
                };
                let mb = &self.materials[yb];
                let law = mats.law(a as u16, b as u16).expect("mapped");
                for (r1, r2) in [(alo, blo), (ahi, bhi), (alo, bhi)] {
                    let p = law.birth(r1, Some(r2));
                    let y = ip2(ma.young, r1, ma.poisson, mb.young, r2, mb.poisson);
                    test(
                        (p.kn, p.ks),
                        y,
                        &format!("'{}'–'{}'", mats.names[a], mats.names[b]),
                    )?;
                }
            }
            for f in &self.facets {
                let wall = &world.walls[f.wall];
                let mw = &self.materials[f.material];
                let law = mats.law(a as u16, wall.material).expect("mapped");
                for r in [alo, ahi] {
                    let p = law.birth(r, None);
                    let y = ip2(mw.young, 2.0 * r, mw.poisson, ma.young, r, ma.poisson);
                    test(
                        (p.kn, p.ks),
                        y,
                        &format!("'{}'–wall '{}'", mats.names[a], wall.name),
                    )?;
                }
            }
        }
        Ok(worst)
    }
}
