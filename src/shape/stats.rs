//! Shape statistics of a closed mesh: size, form, roundness measures used for sand.
//!
//! Definitions (all exact for the polyhedron the mesh describes):
//! - **volume** `V`, **surface area** `A`, **centroid**: by the divergence theorem, summing the
//!   signed tetrahedra (facet, reference point); the second moment of a tetrahedron with one corner
//!   at the reference point and the others `p₁, p₂, p₃` is `V_t/20 (Σ pᵢ pᵢᵀ + s sᵀ)`, `s = Σ pᵢ`.
//! - **equivalent diameter** `d_eq = (6V/π)^(1/3)`, the diameter of the sphere of equal volume.
//! - **principal axes and semi-axes**: the eigenvectors of the covariance of the solid,
//!   `C = (1/V) ∫ (x − x̄)(x − x̄)ᵀ dV`; the ellipsoid with the same `V`-normalised second moments
//!   has semi-axes `√(5 λᵢ)` (a solid ellipsoid of semi-axes `a, b, c` has `C = diag(a², b², c²)/5`).
//!   Sorted `a ≥ b ≥ c`. (`C` is the inertia tensor's complement: `I = ρV (tr C · 1 − C)`, so the
//!   axes are the principal axes of inertia, `a` the axis of least inertia.)
//! - **elongation** `b/a` and **flatness** `c/b` (Zingg's ratios, here of the equivalent ellipsoid;
//!   1 for a sphere, ≈ 0.6–0.9 for natural sand).
//! - **sphericity** (Wadell's true sphericity) `Ψ = π^(1/3) (6V)^(2/3) / A`: the area of the
//!   equal-volume sphere over the actual area; 1 for a sphere, 0.806 for a cube.
//! - **convexity** `V / V_hull`, `V_hull` the volume of the convex hull of the vertices (parry3d's
//!   quickhull); 1 for a convex body.

use std::f64::consts::PI;

use nalgebra::{Matrix3, Point3, SymmetricEigen, Vector3};

use super::error::ShapeError;
use super::mesh::Mesh;

/// Shape statistics of one grain (lengths in the mesh's units; see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ShapeStats {
    /// Enclosed volume.
    pub volume: f64,
    /// Surface area.
    pub area: f64,
    /// Equal-volume sphere diameter `(6V/π)^(1/3)`.
    pub equivalent_diameter: f64,
    /// Centroid of the solid.
    pub centroid: [f64; 3],
    /// Semi-axes `a ≥ b ≥ c` of the ellipsoid with the same second moments.
    pub semi_axes: [f64; 3],
    /// Unit principal directions of `a`, `b`, `c` (a right-handed frame).
    pub axes: [[f64; 3]; 3],
    /// `b/a`.
    pub elongation: f64,
    /// `c/b`.
    pub flatness: f64,
    /// Wadell's sphericity `π^(1/3) (6V)^(2/3) / A`.
    pub sphericity: f64,
    /// Volume of the convex hull.
    pub hull_volume: f64,
    /// `V / V_hull`.
    pub convexity: f64,
}

/// Volume, centroid and covariance `C = (1/V) ∫ (x − x̄)(x − x̄)ᵀ dV` of the solid bounded by
/// `mesh` (outward oriented, closed).
pub fn volume_moments(mesh: &Mesh) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let o = mesh.bbox_centre();
    let mut vol = 0.0;
    let mut first = Vector3::zeros();
    let mut second = Matrix3::zeros();
    for t in 0..mesh.triangles.len() {
        let [a, b, c] = mesh.corners(t).map(|p| p - o);
        let v = a.dot(&b.cross(&c)) / 6.0;
        let s = a + b + c;
        vol += v;
        first += s * (v / 4.0);
        second += (a * a.transpose() + b * b.transpose() + c * c.transpose() + s * s.transpose())
            * (v / 20.0);
    }
    if vol == 0.0 {
        return (0.0, o, Matrix3::zeros());
    }
    let xbar = first / vol;
    let cov = second / vol - xbar * xbar.transpose();
    (vol, o + xbar, (cov + cov.transpose()) * 0.5)
}

/// The statistics of the module docs for a valid mesh (see [`Mesh::validate`]).
pub fn shape_stats(mesh: &Mesh, origin: &str) -> Result<ShapeStats, ShapeError> {
    let (volume, centroid, cov) = volume_moments(mesh);
    let area = mesh.area();
    let eig = SymmetricEigen::new(cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| eig.eigenvalues[j].total_cmp(&eig.eigenvalues[i]));
    let semi = order.map(|i| (5.0 * eig.eigenvalues[i].max(0.0)).sqrt());
    let mut axes = order.map(|i| {
        let v = eig.eigenvectors.column(i);
        [v[0], v[1], v[2]]
    });
    let (ea, eb) = (Vector3::from(axes[0]), Vector3::from(axes[1]));
    axes[2] = ea.cross(&eb).into(); // right-handed
    let hull_volume = hull_volume(mesh, origin)?;
    Ok(ShapeStats {
        volume,
        area,
        equivalent_diameter: (6.0 * volume / PI).cbrt(),
        centroid: centroid.into(),
        semi_axes: semi,
        axes,
        elongation: semi[1] / semi[0],
        flatness: semi[2] / semi[1],
        sphericity: PI.cbrt() * (6.0 * volume).powf(2.0 / 3.0) / area,
        hull_volume,
        convexity: volume / hull_volume,
    })
}

/// Volume of the convex hull of the mesh vertices. parry's quickhull is not documented to be
/// panic-free on every point set, so a panic is caught and reported as an error.
fn hull_volume(mesh: &Mesh, origin: &str) -> Result<f64, ShapeError> {
    let c = mesh.bbox_centre();
    let pts: Vec<Point3<f64>> = mesh.vertices.iter().map(|v| Point3::from(v - c)).collect();
    let hull = std::panic::catch_unwind(|| parry3d_f64::transformation::convex_hull(&pts));
    let (hv, ht) = hull.map_err(|_| ShapeError::Hull {
        origin: origin.to_string(),
    })?;
    let v: f64 = ht
        .iter()
        .map(|t| {
            let [a, b, c] = t.map(|i| hv[i as usize].coords);
            a.dot(&b.cross(&c))
        })
        .sum::<f64>()
        / 6.0;
    Ok(v.abs())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn unit_tetrahedron_moments() {
        // Corners 0, e1, e2, e3: V = 1/6, centroid (1/4, 1/4, 1/4), and
        // ∫x² dV = 1/60, ∫xy dV = 1/120, so C_xx = (1/60)/(1/6) − 1/16 = 3/80,
        // C_xy = (1/120)/(1/6) − 1/16 = −1/80.
        let m = Mesh {
            vertices: vec![Vector3::zeros(), Vector3::x(), Vector3::y(), Vector3::z()],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        };
        let (v, c, cov) = volume_moments(&m);
        // Round-off only (a handful of operations on small exact numbers).
        assert!((v - 1.0 / 6.0).abs() < 1e-15);
        assert!((c - Vector3::repeat(0.25)).norm() < 1e-15);
        assert!((cov[(0, 0)] - 3.0 / 80.0).abs() < 1e-15);
        assert!((cov[(0, 1)] + 1.0 / 80.0).abs() < 1e-15);
    }
}
