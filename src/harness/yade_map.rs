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
//! Sphere–sphere contacts have `R1 = r1`, `R2 = r2`. Walls are YADE **facets**: one large
//! triangle per plane (see [`FACET_INRADIUS`]); the inner surface of a finite cylinder as `N`
//! rectangles (two triangles each) and a flat ring face as `N` trapezoids, on the regular polygon
//! of the circle's area ([`RingPolygon`], `N` from [`RING_DEVIATION`]). The geometry functor
//! `Ig2_Facet_Sphere_ScGeom` sets `R1 = 2r` (facet) and `R2 = r` (sphere) and puts the contact
//! point in the middle of the overlap, as we do. (YADE's `Wall` puts it on the wall surface, so
//! the relative velocity uses the arm `r − δ` while the torque uses `r − δ/2`: an `O(δ/r)`
//! difference in the tangential kinematics that facets avoid.)
//!
//! What facets do not reproduce of our cylinder and ring walls (`engine::wall`): a facet also
//! touches a sphere at its **edges and corners**. Ours act only while the sphere's centre lies in
//! the wall's extent (a cylinder between its end planes, a ring face between its radii), and a
//! polygon has edges where the circle has none: a sphere near the edge between two adjacent
//! facets touches both (the second through its edge, overlap `r − √(s² + (r − δ)²)` at distance
//! `s` from the edge, so for `s < √(2rδ)`), and a sphere straddling the rim of a ring touches the
//! polygon's end edge where ours feels nothing. The YADE script counts these contacts
//! (`yade_checks.json`, `facet_contacts`). Not mapped: a wall servo-controlled by the engine's
//! own proportional law (`WallMotion::Servo`), and cylinders or rings that would need more than
//! 4096 facets.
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
    /// The polygon of every faceted cylinder and flat ring (left out without them).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub rings: Vec<YadeRing>,
}

/// Largest distance between a faceted circle and the true one, as a fraction of the smallest
/// sphere radius of the case. The polygon has the circle's area (see [`RingPolygon`]), so the
/// faces lie inside the circle by `R − a` and the corners outside by `a/cos(π/N) − R`; with
/// `x = π/N` these are `R·x²/6` and `R·x²/3` to leading order, so `N = ⌈π·√(R/(3·ε))⌉` (rounded up
/// to a multiple of 4, so that faces are normal to ±x and ±y) keeps the larger below `ε`.
pub const RING_DEVIATION: f64 = 0.005;

/// A cylinder's or flat ring's circle of radius `R` as a regular polygon of `N` sides with the
/// circle's area: apothem `a = R·√(x/tan x)`, `x = π/N`; vertex `j` at angle `(2j + 1)·x` from
/// `t1`, so face 0 is normal to `t1`.
#[derive(Debug, Clone, Copy)]
pub struct RingPolygon {
    pub radius: f64,
    pub segments: usize,
    pub apothem: f64,
    pub vertex_radius: f64,
}

/// What a faceted ring is, for the record (`state.json` `yade.rings`).
#[derive(Debug, Clone, Serialize)]
pub struct YadeRing {
    pub wall: usize,
    pub radius: f64,
    pub segments: usize,
    pub apothem: f64,
    pub vertex_radius: f64,
    /// `max(R − a, a/cos(π/N) − R)`, m.
    pub max_deviation: f64,
}

impl RingPolygon {
    /// The polygon for a circle of `radius` met by spheres of radius at least `r_min`.
    pub fn new(
        radius: f64,
        r_min: f64,
        wall: &crate::engine::wall::Wall,
    ) -> Result<Self, MapError> {
        if !(radius > 0.0 && r_min.is_finite() && r_min > 0.0) {
            return Err(MapError(format!(
                "wall '{}': a ring of radius {radius:e} m met by spheres of radius {r_min:e} m cannot be faceted",
                wall.name
            )));
        }
        let eps = RING_DEVIATION * r_min;
        let n = (std::f64::consts::PI * (radius / (3.0 * eps)).sqrt()).ceil() as usize;
        let n = n.div_ceil(4).max(2) * 4;
        if n > 4096 {
            return Err(MapError(format!(
                "wall '{}': a ring of radius {radius:e} m would need {n} facets to stay within {eps:e} m of the circle",
                wall.name
            )));
        }
        let x = std::f64::consts::PI / n as f64;
        let apothem = radius * (x / x.tan()).sqrt();
        Ok(RingPolygon {
            radius,
            segments: n,
            apothem,
            vertex_radius: apothem / x.cos(),
        })
    }

    /// Vertex `j` (mod N) of the polygon centred on `c` in the plane spanned by `t1`, `t2`.
    pub fn vertex(&self, c: &Vec3, t1: &Vec3, t2: &Vec3, j: usize) -> Vec3 {
        let ang =
            (2 * (j % self.segments) + 1) as f64 * std::f64::consts::PI / self.segments as f64;
        c + (t1 * ang.cos() + t2 * ang.sin()) * self.vertex_radius
    }

    pub fn max_deviation(&self) -> f64 {
        (self.radius - self.apothem).max(self.vertex_radius - self.radius)
    }

    fn summary(&self, wall: usize) -> YadeRing {
        YadeRing {
            wall,
            radius: self.radius,
            segments: self.segments,
            apothem: self.apothem,
            vertex_radius: self.vertex_radius,
            max_deviation: self.max_deviation(),
        }
    }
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

pub use crate::engine::wall::tangent_basis as plane_basis;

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
        // Walls as facets: a plane as one large triangle, a cylinder and a flat ring as polygons.
        let centroid = {
            let b = &world.state.bodies;
            b.pos.iter().fold(Vec3::zeros(), |s, p| s + p) / b.len().max(1) as f64
        };
        let r_min = ranges
            .iter()
            .flatten()
            .map(|r| r.0)
            .fold(f64::INFINITY, f64::min);
        let mut facets = Vec::new();
        let mut rings = Vec::new();
        for (k, w) in world.walls.iter().enumerate() {
            let velocity = match &w.motion {
                WallMotion::Fixed => Vec3::zeros(),
                WallMotion::Velocity(v) => *v,
                WallMotion::Servo { .. } => {
                    return Err(MapError(format!(
                        "wall '{}' is servo-controlled by the engine's proportional law; only fixed and prescribed-velocity walls are mapped (a scenario's own servo is exported as `servo`)",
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
            let vel = [velocity.x, velocity.y, velocity.z];
            let mut push = |vertices: [Vec3; 3]| {
                facets.push(YadeFacet {
                    wall: k,
                    material: mi,
                    vertices: vertices.map(|p| [p.x, p.y, p.z]),
                    velocity: vel,
                })
            };
            match &w.shape {
                WallShape::Plane { point, normal } => {
                    // Equilateral triangle centred on the projection of the centroid.
                    let c = centroid - normal * (centroid - point).dot(normal);
                    let (t1, t2) = plane_basis(normal);
                    let rc = 2.0 * FACET_INRADIUS;
                    let v = |deg: f64| {
                        let ang = deg.to_radians();
                        c + (t1 * ang.cos() + t2 * ang.sin()) * rc
                    };
                    push([v(90.0), v(210.0), v(330.0)]);
                }
                WallShape::Cylinder {
                    base,
                    axis,
                    radius,
                    height,
                } => {
                    let poly = RingPolygon::new(*radius, r_min, w)?;
                    let (t1, t2) = plane_basis(axis);
                    let top = axis * *height;
                    for j in 0..poly.segments {
                        let (p, q) = (
                            poly.vertex(base, &t1, &t2, j),
                            poly.vertex(base, &t1, &t2, j + 1),
                        );
                        // Inner side: counter-clockwise seen from the axis.
                        push([p, p + top, q + top]);
                        push([p, q + top, q]);
                    }
                    rings.push(poly.summary(k));
                }
                WallShape::Annulus {
                    centre,
                    normal,
                    inner,
                    outer,
                } => {
                    let poly = RingPolygon::new(*inner, r_min, w)?;
                    let (t1, t2) = plane_basis(normal);
                    // Outer polygon: the same angles, apothem `outer`.
                    let out = outer / (std::f64::consts::PI / poly.segments as f64).cos();
                    for j in 0..poly.segments {
                        let (p, q) = (
                            poly.vertex(centre, &t1, &t2, j),
                            poly.vertex(centre, &t1, &t2, j + 1),
                        );
                        let (po, qo) = (
                            centre + (p - centre) * (out / poly.vertex_radius),
                            centre + (q - centre) * (out / poly.vertex_radius),
                        );
                        // Counter-clockwise seen from the side `normal` points to (t1 × t2 = normal).
                        push([p, po, qo]);
                        push([p, qo, q]);
                    }
                    rings.push(poly.summary(k));
                }
            }
        }
        let m = YadeMapping {
            materials,
            sphere_material,
            friction_angles,
            facets,
            rings,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::wall::{Wall, WallMotion, WallShape};

    fn ring() -> Wall {
        Wall::new(
            "ring",
            WallShape::Cylinder {
                base: Vec3::zeros(),
                axis: Vec3::z(),
                radius: 4e-3,
                height: 1e-3,
            },
            WallMotion::Fixed,
            0,
        )
    }

    #[test]
    fn ring_polygon_has_the_circle_area_and_stays_within_the_stated_deviation() {
        let (r, r_min) = (4e-3, 0.3e-3);
        let p = RingPolygon::new(r, r_min, &ring()).unwrap();
        assert!(p.segments.is_multiple_of(4), "{p:?}");
        let x = std::f64::consts::PI / p.segments as f64;
        // Area N·a²·tan(π/N) against πR²: round-off only (a few ulps of the square root).
        let area = p.segments as f64 * p.apothem * p.apothem * x.tan();
        assert!((area / (std::f64::consts::PI * r * r) - 1.0).abs() < 1e-14);
        // The deviation bound is what N was chosen for; one segment fewer (a multiple of 4 below)
        // would exceed it, so N is not larger than needed by more than the rounding to 4.
        assert!(p.max_deviation() <= RING_DEVIATION * r_min, "{p:?}");
        let fewer = p.segments - 4;
        let xf = std::f64::consts::PI / fewer as f64;
        let af = r * (xf / xf.tan()).sqrt();
        assert!(af / xf.cos() - r > RING_DEVIATION * r_min * 0.9, "{fewer}");
        // Face 0 is normal to t1: its midpoint lies on t1 at the apothem.
        let (t1, t2) = plane_basis(&Vec3::z());
        let mid = (p.vertex(&Vec3::zeros(), &t1, &t2, p.segments - 1)
            + p.vertex(&Vec3::zeros(), &t1, &t2, 0))
            * 0.5;
        assert!((mid - t1 * p.apothem).norm() < 1e-15, "{mid:?}");
    }

    #[test]
    fn ring_polygon_refuses_what_it_cannot_facet() {
        let e = RingPolygon::new(4e-3, 0.0, &ring()).unwrap_err();
        assert!(e.to_string().contains("wall 'ring'"), "{e}");
        let e = RingPolygon::new(1.0, 1e-7, &ring()).unwrap_err();
        assert!(e.to_string().contains("facets"), "{e}");
    }
}
