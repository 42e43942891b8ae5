//! Bubble packing: a closed mesh → a clump of overlapping spheres inside it.
//!
//! Two parameters, named as in PFC's bubble pack (after Taghavi 2011), the paper's tool:
//! - `ratio` ∈ (0, 1]: the smallest sphere radius over the largest;
//! - `distance` ∈ [0, 180): the smoothness angle in degrees; larger is smoother, with more
//!   spheres closer to the surface.
//!
//! # Algorithm
//!
//! 1. **Candidates.** At each mesh vertex `v` with inward unit normal `n` (minus the
//!    angle-weighted pseudo-normal, [`Mesh::vertex_normals`]) the candidate is the largest sphere
//!    tangent to the surface at `v` and inside the mesh: centre `c(r) = v + r n`, radius `r`.
//!
//!    (a) *Shrinking ball on the vertices* (Ma et al. 2012, a medial-axis method for sampled
//!    surfaces): start from half the bounding-box diagonal; while another vertex `p` lies inside
//!    the ball, shrink to the ball tangent at `v` through the nearest such `p`,
//!    `r = |p − v|² / (2 n·(p − v))` (nearest-vertex queries on an R-tree, crate `rstar`). The
//!    vertices sample the smooth surface, so next to `v` this stops at the local curvature radius
//!    (a neighbour at lateral distance `x` lies `x²/2ρ` below the tangent plane, the sphere
//!    `x²/2r`), not at zero as a test against the facets would: every vertex of a faceted body is
//!    a cone point that no tangent sphere clears exactly.
//!
//!    (b) *Check against the facets*: the ball is kept if its centre is inside the mesh and its
//!    distance to the surface is at least `r − δ(r)` (parry3d's point projection onto the mesh,
//!    inside/outside from the pseudo-normals), otherwise `r` is bisected down
//!    ([`BISECTION_STEPS`] halvings) under the same test. `δ(r)` lets the sphere cross the facets
//!    by the amount a faceted surface departs from a smooth one: a chord of length `e` on a
//!    sphere of radius `r` lies `e²/(8r)` inside it, so a sphere tangent at a vertex of a finely
//!    faceted smooth body pokes out of the neighbouring facets by about that much. We allow twice
//!    that, capped at a fraction [`MAX_PROTRUSION`] of `r`: `δ(r) = min(e_v²/(4r),
//!    MAX_PROTRUSION · r)`, `e_v` the longest edge at `v`. On fine meshes (b) rarely changes
//!    anything; on coarse ones (a cube of 12 facets, whose corners' vertex ball is the
//!    circumscribed sphere) it does: a sharp corner gives no sphere.
//! 2. **Order.** Candidates are sorted by decreasing radius (ties by vertex index); `r_max` is the
//!    first. Candidates below `ratio · r_max` are never used.
//! 3. **Spacing from `distance`.** Two equal spheres of radius `r` with centres `s` apart meet in
//!    a valley whose surface angle is `180° − 2 asin(s/2r)`; a smoothness angle `d` thus allows a
//!    spacing `s = 2r cos(d/2)`, and the valley then lies `h = r (1 − sin(d/2))` below the spheres'
//!    envelope, at `s/2` from each tangent point. On a surface the spheres sit in a
//!    two-dimensional arrangement whose deepest points are not the pair valleys but the centres of
//!    triangles of neighbouring spheres, `ℓ/√3` from each for spacing `ℓ`. Putting that point at
//!    the pair valley's offset `s/2` gives the spacing `ℓ = (√3/2) s = √3 r cos(d/2)`.
//! 4. **Greedy claims.** Go through the candidates in order; accept one when its own vertex is not
//!    yet claimed, and let it claim every vertex within the spacing `ℓ` of its tangent point,
//!    measured as the distance to the sphere: `|v − c| − r ≤ H = √(r² + ℓ²) − r` (the distance of
//!    a point at `ℓ` on the tangent plane). The next sphere then lands just beyond `ℓ`: neighbours
//!    end up about `ℓ` apart and the surface between them is represented to about `h`. Stop at the
//!    first candidate below `ratio · r_max`; vertices no usable candidate claims (sharp tips and
//!    bumps finer than `ratio · r_max`) stay unrepresented. The accepted spheres are the clump.
//!
//! Why claims reach `ℓ` and not `h`: a rule "a vertex is covered when it lies within `h` of a
//! sphere" lets a sphere cover only `r cos(d/2) = s/2` around its tangent point, so greedy
//! acceptance puts the next sphere at `s/2`, twice as dense as the smoothness asks: at
//! `d = 140°` that packs the procedural grains with ≈ 50 spheres (2–3 % volume loss) and realises
//! a valley angle of ≈ 160°. The spacing rule gives ≈ 25 (the paper's count at 0.55 / 140).
//!
//! `ℓ` falls from `√3 r` at `d = 0` to 0 as `d → 180°`, so a larger `distance` claims less per
//! sphere and puts neighbours closer: as `d → 180°` every usable candidate is accepted and the
//! clump tends to the union of all vertex balls, the mesh's medial-ball approximation. A smaller
//! `ratio` only extends the list of usable candidates, so the clump for a smaller `ratio`
//! contains the one for a larger ratio and has at least as many spheres. The sphere count is not
//! provably monotone in `distance` (a greedy cover), but it was in every case measured (the tests
//! sweep it). Everything is deterministic: no randomness, fixed orders, one thread per mesh.

use nalgebra::{Point3, Vector3};
use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::{TriMesh, TriMeshFlags};
use rstar::primitives::GeomWithData;
use rstar::RTree;

use super::error::ShapeError;
use super::mesh::Mesh;

/// Halvings of the radius bracket where the facets cut the vertex ball: `2⁻²⁰ ≈ 1e-6` of it,
/// far below the facet sag that limits the radius anyway.
pub const BISECTION_STEPS: usize = 20;

/// Most shrinking steps per vertex (the loop ends long before on grain meshes).
pub const SHRINK_STEPS: usize = 100;

/// Largest protrusion of a candidate sphere through the facets, as a fraction of its radius
/// (reached only where facets are coarse compared with the sphere, see the module docs).
pub const MAX_PROTRUSION: f64 = 0.05;

/// The two bubble-packing parameters, checked.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BubbleParams {
    /// Smallest over largest sphere radius, (0, 1].
    pub ratio: f64,
    /// Smoothness angle, degrees, [0, 180).
    pub distance: f64,
}

impl BubbleParams {
    /// Checks the ranges.
    pub fn new(ratio: f64, distance: f64) -> Result<Self, ShapeError> {
        if !(ratio.is_finite() && ratio > 0.0 && ratio <= 1.0) {
            return Err(ShapeError::parameter(
                "ratio",
                ratio,
                "a number in (0, 1]: smallest over largest sphere radius (the paper: 0.55)",
            ));
        }
        if !(distance.is_finite() && (0.0..180.0).contains(&distance)) {
            return Err(ShapeError::parameter(
                "distance",
                distance,
                "an angle in [0, 180) degrees: the smoothness, larger gives more spheres \
                 (the paper: 140)",
            ));
        }
        Ok(BubbleParams { ratio, distance })
    }

    /// Valley depth `h = r (1 − sin(d/2))` between two spheres of radius `r` at the spacing.
    pub fn depth(&self, r: f64) -> f64 {
        r * (1.0 - (self.distance.to_radians() / 2.0).sin())
    }

    /// Valley spacing `s = 2r cos(d/2)` for two spheres of radius `r`.
    pub fn spacing(&self, r: f64) -> f64 {
        2.0 * r * (self.distance.to_radians() / 2.0).cos()
    }

    /// Claim radius `ℓ = (√3/2) s`: the spacing of three spheres whose common valley point
    /// (the centre of their triangle, `ℓ/√3` from each) lies at the pair valley's offset `s/2`.
    pub fn claim_radius(&self, r: f64) -> f64 {
        0.5 * 3f64.sqrt() * self.spacing(r)
    }

    /// Claim depth `H = √(r² + ℓ²) − r`: how far a point of the sphere's tangent plane at the
    /// claim radius is from the sphere.
    pub fn claim_depth(&self, r: f64) -> f64 {
        let l = self.claim_radius(r);
        (r * r + l * l).sqrt() - r
    }
}

/// The clump of a mesh, with what the packing saw.
#[derive(Debug, Clone, PartialEq)]
pub struct Packing {
    /// Accepted spheres (centre, radius), in the mesh's frame and units, largest first.
    pub spheres: Vec<(Vector3<f64>, f64)>,
    /// Largest candidate radius.
    pub r_max: f64,
    /// Vertices no accepted sphere claims when the usable candidates ran out.
    pub uncovered: usize,
}

/// Packs `mesh` (already validated) with spheres; `origin` names it in errors.
pub fn bubble_pack(mesh: &Mesh, params: BubbleParams, origin: &str) -> Result<Packing, ShapeError> {
    let radii = candidate_radii(mesh);
    let normals = mesh.vertex_normals();
    let mut order: Vec<usize> = (0..radii.len()).collect();
    order.sort_by(|&i, &j| radii[j].total_cmp(&radii[i]).then(i.cmp(&j)));
    let r_max = order.first().map(|&i| radii[i]).unwrap_or(0.0);
    let (lo, hi) = mesh.bbox();
    // A largest candidate below 1e-4 of the mesh size is bisection's lower end: no vertex admits
    // a tangent sphere.
    if r_max.is_nan() || r_max <= 1e-4 * (hi - lo).norm() {
        return Err(ShapeError::Packing {
            origin: origin.to_string(),
            why: "no vertex admits a tangent sphere inside the mesh (every vertex is a sharp \
                  corner or edge at this facet size; refine the mesh)"
                .into(),
        });
    }
    let min_r = params.ratio * r_max;
    let mut covered = vec![false; mesh.vertices.len()];
    let mut spheres = Vec::new();
    for &i in &order {
        let r = radii[i];
        if r < min_r {
            break;
        }
        if covered[i] {
            continue;
        }
        let c = mesh.vertices[i] - normals[i] * r;
        let depth = params.claim_depth(r);
        for (j, v) in mesh.vertices.iter().enumerate() {
            if (v - c).norm() - r <= depth {
                covered[j] = true;
            }
        }
        covered[i] = true;
        spheres.push((c, r));
    }
    Ok(Packing {
        spheres,
        r_max,
        uncovered: covered.iter().filter(|&&c| !c).count(),
    })
}

/// Radius of the candidate sphere at every vertex (step 1 of the module docs).
pub fn candidate_radii(mesh: &Mesh) -> Vec<f64> {
    let tm = TriMesh::with_flags(
        mesh.vertices.iter().map(|v| Point3::from(*v)).collect(),
        mesh.triangles.clone(),
        TriMeshFlags::ORIENTED,
    );
    let tree = RTree::bulk_load(
        mesh.vertices
            .iter()
            .enumerate()
            .map(|(i, v)| GeomWithData::new([v.x, v.y, v.z], i))
            .collect(),
    );
    let inward: Vec<Vector3<f64>> = mesh.vertex_normals().into_iter().map(|n| -n).collect();
    let mut longest = vec![0.0f64; mesh.vertices.len()];
    for t in 0..mesh.triangles.len() {
        let p = mesh.corners(t);
        for k in 0..3 {
            let e = (p[(k + 1) % 3] - p[k]).norm();
            for i in [mesh.triangles[t][k], mesh.triangles[t][(k + 1) % 3]] {
                longest[i as usize] = longest[i as usize].max(e);
            }
        }
    }
    let (lo, hi) = mesh.bbox();
    let size = (hi - lo).norm();
    mesh.vertices
        .iter()
        .enumerate()
        .map(|(i, v)| {
            let n = inward[i];
            let r = shrinking_ball(&tree, i, v, &n, 0.5 * size);
            let e2 = longest[i] * longest[i];
            let fits = |r: f64| {
                if r <= 0.0 {
                    return true;
                }
                let c = Point3::from(v + n * r);
                let proj = tm.project_local_point(&c, false);
                let allowance = (e2 / (4.0 * r)).min(MAX_PROTRUSION * r);
                proj.is_inside && (proj.point - c).norm() >= r - allowance
            };
            if fits(r) {
                return r;
            }
            // Coarse facets: the vertices do not bound the solid closely enough; bisect with
            // the facets themselves.
            let (mut a, mut b) = (0.0, r);
            for _ in 0..BISECTION_STEPS {
                let m = 0.5 * (a + b);
                if fits(m) {
                    a = m;
                } else {
                    b = m;
                }
            }
            a
        })
        .collect()
}

/// Largest ball tangent at vertex `i` (position `v`, inward normal `n`) with no other vertex
/// inside, by shrinking (Ma et al. 2012): start at radius `r0`; while the vertex `p` nearest the
/// centre `c = v + r n` is inside, replace `r` by the radius of the ball tangent at `v` through
/// `p`, `|p − v|² / (2 n·(p − v))`. The radius falls at each step and the loop ends when no
/// vertex is inside (typically after 3–8 steps).
fn shrinking_ball(
    tree: &RTree<GeomWithData<[f64; 3], usize>>,
    i: usize,
    v: &Vector3<f64>,
    n: &Vector3<f64>,
    r0: f64,
) -> f64 {
    let mut r = r0;
    for _ in 0..SHRINK_STEPS {
        let c = v + n * r;
        let Some(p) = tree
            .nearest_neighbor_iter(&[c.x, c.y, c.z])
            .find(|p| p.data != i)
        else {
            return r;
        };
        let p = Vector3::from(*p.geom());
        // Inside by more than round-off (the point the previous step went through lies on the
        // sphere, at |p − c| = r up to ~1e-16 r).
        if (p - c).norm() >= r * (1.0 - 1e-12) {
            return r;
        }
        let d = p - v;
        let along = n.dot(&d);
        if along <= 0.0 {
            // Cannot happen for a point inside a ball tangent at v (it lies on the inner side);
            // guards against round-off.
            return r;
        }
        r = d.norm_squared() / (2.0 * along);
    }
    r
}

/// Signed distance from `p` to the surface of the union of `spheres`: positive outside (then
/// exact: `min_k (|p − c_k| − r_k)`), negative inside, where `min_k (|p − c_k| − r_k)` is minus
/// the depth below the surface of the deepest ball, a lower bound of the true depth.
pub fn union_distance(p: &Vector3<f64>, spheres: &[(Vector3<f64>, f64)]) -> f64 {
    spheres
        .iter()
        .map(|(c, r)| (p - c).norm() - r)
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::shape::procedural::icosphere;

    #[test]
    fn parameters_out_of_range_are_refused() {
        for (r, d) in [
            (0.0, 140.0),
            (1.1, 140.0),
            (f64::NAN, 140.0),
            (0.5, 180.0),
            (0.5, -1.0),
        ] {
            let e = BubbleParams::new(r, d).unwrap_err();
            assert!(matches!(e, ShapeError::Parameter { .. }), "{e}");
        }
        assert!(BubbleParams::new(1.0, 0.0).is_ok());
    }

    #[test]
    fn depth_matches_the_two_sphere_valley() {
        // Two spheres r = 1 spaced s = 2 cos(d/2): the valley point is sqrt(1 − s²/4) above the
        // centre line, the envelope 1 above it; the difference is h(1).
        let p = BubbleParams::new(0.5, 140.0).unwrap();
        let s = 2.0 * (70f64).to_radians().cos();
        let valley = (1.0 - s * s / 4.0).sqrt();
        // Both sides are a few operations on O(1) numbers: round-off only.
        assert!((p.depth(1.0) - (1.0 - valley)).abs() < 1e-14);
    }

    #[test]
    fn sphere_gives_one_sphere() {
        let m = icosphere(3).map(|v| v * 2.0);
        let p = bubble_pack(&m, BubbleParams::new(0.55, 140.0).unwrap(), "s").unwrap();
        assert_eq!(p.spheres.len(), 1, "{:?}", p.spheres);
        let (c, r) = p.spheres[0];
        // The facets of a 642-vertex icosphere lie up to e²/(8R) ≈ 0.3 % inside its vertices;
        // the sphere may exceed R by e²/(16R) ≈ 0.15 %: 1 % brackets both.
        assert!((r - 2.0).abs() < 0.02, "r = {r}");
        assert!(c.norm() < 0.02, "centre {c}");
    }
}
