//! Procedural sand grains: rough, elongated, flattened star-shaped bodies as closed meshes.
//!
//! No CT scans of the paper's sand are at hand, so grains are made the way shape studies describe
//! real sand (Garboczi 2002; Masad et al.): a radius function on the unit sphere expanded in real
//! spherical harmonics, dominated by an ellipsoid and decaying with degree. Here, for a direction
//! `u`,
//!
//! ```text
//! r(u) = r_ell(u) · exp(f(u)),   r_ell(u) = ( (u_x/a)² + (u_y/b)² + (u_z/c)² )^(−1/2),
//! f(u) = ε · g(u) / rms(g),       g(u) = Σ_{l=2..L} Σ_{m=−l..l} ξ_lm l^(−β) Y_lm(u),  ξ_lm ~ N(0, 1)
//! ```
//!
//! - semi-axes `a = 1 ≥ b ≥ c` with elongation `b/a` and flatness `c/b` drawn uniformly in
//!   [`GrainParams::elongation`] and [`GrainParams::flatness`] (sand: ≈ 0.6–0.9);
//! - roughness `ε` (RMS of the log-radius perturbation, over the mesh vertices) drawn uniformly in
//!   [`GrainParams::roughness`]; degrees 2 to `L` = [`GrainParams::max_degree`] with amplitudes
//!   falling as `l^(−β)`, [`GrainParams::spectral_exponent`]. The defaults (ε ∈ [0.08, 0.16],
//!   β = 1.5, L = 10) were chosen so the grains' Wadell sphericity (≈ 0.80–0.92) and convexity
//!   (≈ 0.82–0.96) fall in the ranges reported for natural sands, and so that bubble packing at
//!   the paper's 0.55 / 140 gives its ≈ 25 spheres (see [`super::bubble`]); smoother grains
//!   (ε ≈ 0.04–0.09, β = 2, L = 8) look like rounded beach sand (sphericity ≈ 0.94, convexity ≈ 0.99)
//!   and pack into ≈ 17 spheres;
//! - `exp` keeps the radius positive, so the body is star-shaped about the origin and the radial
//!   image of a sphere triangulation is a closed, non-self-intersecting surface; every facet is
//!   checked to face away from the origin (the map is a graph over the sphere), and a draw that
//!   would fold a facet is redrawn with half the roughness;
//! - the surface is the image of a subdivided icosahedron ([`icosphere`]: `20 · 4^k` facets,
//!   `k` = [`GrainParams::subdivisions`], 1280 facets at k = 3), turned by a uniformly random
//!   rotation and scaled to an equivalent-volume diameter drawn uniformly in
//!   [`GrainParams::diameter`] (0.9–2.1 mm, the paper's sand).
//!
//! All randomness comes from the `Pcg64` the caller passes in, in a fixed order of draws.

use std::collections::HashMap;
use std::f64::consts::PI;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::Rng;
use rand_pcg::Pcg64;

use super::mesh::Mesh;

/// Bumped whenever the generator's output for a given seed changes (part of the cache key).
pub const GENERATOR_VERSION: u32 = 1;

/// The ranges procedural grains are drawn from (see the module docs for the model).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct GrainParams {
    /// Icosahedron subdivisions: `20 · 4^k` facets.
    pub subdivisions: u32,
    /// Range of the elongation `b/a` of the underlying ellipsoid.
    pub elongation: (f64, f64),
    /// Range of the flatness `c/b` of the underlying ellipsoid.
    pub flatness: (f64, f64),
    /// Range of the RMS of the log-radius perturbation.
    pub roughness: (f64, f64),
    /// Highest spherical-harmonic degree of the perturbation.
    pub max_degree: usize,
    /// Amplitudes fall as `l^(−spectral_exponent)`.
    pub spectral_exponent: f64,
    /// Range of the equivalent-volume diameter, m.
    pub diameter: (f64, f64),
}

impl Default for GrainParams {
    fn default() -> Self {
        GrainParams {
            subdivisions: 3,
            elongation: (0.6, 0.9),
            flatness: (0.6, 0.9),
            roughness: (0.08, 0.16),
            max_degree: 10,
            spectral_exponent: 1.5,
            diameter: (0.9e-3, 2.1e-3),
        }
    }
}

/// Number of example grains shipped as `shapes/grain_<k>.stl`.
pub const EXAMPLE_COUNT: usize = 6;

/// Seed of the shipped example grains.
pub const EXAMPLE_SEED: u64 = 2650;

/// The shipped example grains (m), drawn in order from `Pcg64::seed_from_u64(EXAMPLE_SEED)` with
/// the default parameters; written in millimetres.
pub fn examples() -> Vec<Mesh> {
    use rand::SeedableRng;
    let mut rng = Pcg64::seed_from_u64(EXAMPLE_SEED);
    let p = GrainParams::default();
    (0..EXAMPLE_COUNT).map(|_| grain(&mut rng, &p)).collect()
}

/// The 80-byte STL header of a shipped example (never starting with "solid").
pub fn example_header(path: &std::path::Path) -> String {
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_default();
    format!("sandrubber procedural {stem}, seed {EXAMPLE_SEED}, units: mm")
}

/// One procedural grain (in metres, centred near the origin), drawn from `rng`.
pub fn grain(rng: &mut Pcg64, p: &GrainParams) -> Mesh {
    let sphere = icosphere(p.subdivisions);
    let elong = rng.gen_range(p.elongation.0..=p.elongation.1);
    let flat = rng.gen_range(p.flatness.0..=p.flatness.1);
    let (a, b) = (1.0, elong);
    let c = b * flat;
    let mut eps = rng.gen_range(p.roughness.0..=p.roughness.1);
    let lmax = p.max_degree.max(2);
    let coeffs: Vec<f64> = (2..=lmax)
        .flat_map(|l| (0..2 * l + 1).map(move |_| l))
        .map(|l| normal(rng) * (l as f64).powf(-p.spectral_exponent))
        .collect();
    let rotation = random_rotation(rng);
    let target_d = rng.gen_range(p.diameter.0..=p.diameter.1);

    let g: Vec<f64> = sphere
        .vertices
        .iter()
        .map(|u| harmonic_sum(u, lmax, &coeffs))
        .collect();
    let rms = (g.iter().map(|x| x * x).sum::<f64>() / g.len() as f64).sqrt();
    let mesh = loop {
        let m = Mesh {
            vertices: sphere
                .vertices
                .iter()
                .zip(&g)
                .map(|(u, gi)| {
                    let r_ell =
                        1.0 / ((u.x / a).powi(2) + (u.y / b).powi(2) + (u.z / c).powi(2)).sqrt();
                    let f = if rms > 0.0 { eps * gi / rms } else { 0.0 };
                    u * (r_ell * f.exp())
                })
                .collect(),
            triangles: sphere.triangles.clone(),
        };
        if is_radial_graph(&m) || eps < 1e-6 {
            break m;
        }
        eps *= 0.5;
    };
    let scale = target_d / equivalent_diameter(mesh.signed_volume());
    mesh.map(|v| rotation * v * scale)
}

/// `d = (6V/π)^(1/3)`.
fn equivalent_diameter(volume: f64) -> f64 {
    (6.0 * volume / PI).cbrt()
}

/// True when every facet faces away from the origin (its outward normal has a positive
/// component along its centroid), i.e. the surface is a graph over the unit sphere.
pub fn is_radial_graph(m: &Mesh) -> bool {
    (0..m.triangles.len()).all(|t| {
        let [p0, p1, p2] = m.corners(t);
        let n = (p1 - p0).cross(&(p2 - p0));
        n.dot(&(p0 + p1 + p2)) > 0.0
    })
}

/// Unit sphere from an icosahedron subdivided `k` times (edge midpoints pushed onto the sphere):
/// `10 · 4^k + 2` vertices, `20 · 4^k` outward-oriented facets.
pub fn icosphere(k: u32) -> Mesh {
    let t = (1.0 + 5f64.sqrt()) / 2.0;
    let mut v: Vec<Vector3<f64>> = [
        [-1.0, t, 0.0],
        [1.0, t, 0.0],
        [-1.0, -t, 0.0],
        [1.0, -t, 0.0],
        [0.0, -1.0, t],
        [0.0, 1.0, t],
        [0.0, -1.0, -t],
        [0.0, 1.0, -t],
        [t, 0.0, -1.0],
        [t, 0.0, 1.0],
        [-t, 0.0, -1.0],
        [-t, 0.0, 1.0],
    ]
    .iter()
    .map(|p| Vector3::from(*p).normalize())
    .collect();
    let mut f: Vec<[u32; 3]> = vec![
        [0, 11, 5],
        [0, 5, 1],
        [0, 1, 7],
        [0, 7, 10],
        [0, 10, 11],
        [1, 5, 9],
        [5, 11, 4],
        [11, 10, 2],
        [10, 7, 6],
        [7, 1, 8],
        [3, 9, 4],
        [3, 4, 2],
        [3, 2, 6],
        [3, 6, 8],
        [3, 8, 9],
        [4, 9, 5],
        [2, 4, 11],
        [6, 2, 10],
        [8, 6, 7],
        [9, 8, 1],
    ];
    for _ in 0..k {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut next = Vec::with_capacity(f.len() * 4);
        for tri in &f {
            let mut m = [0u32; 3];
            for e in 0..3 {
                let (a, b) = (tri[e], tri[(e + 1) % 3]);
                let key = (a.min(b), a.max(b));
                m[e] = *mid.entry(key).or_insert_with(|| {
                    v.push(((v[a as usize] + v[b as usize]) * 0.5).normalize());
                    (v.len() - 1) as u32
                });
            }
            next.push([tri[0], m[0], m[2]]);
            next.push([tri[1], m[1], m[0]]);
            next.push([tri[2], m[2], m[1]]);
            next.push([m[0], m[1], m[2]]);
        }
        f = next;
    }
    Mesh {
        vertices: v,
        triangles: f,
    }
}

/// Ellipsoid with semi-axes `a, b, c` along x, y, z: the icosphere of `k` subdivisions with
/// each vertex scaled by the axes (vertices on the ellipsoid, facets inside it).
pub fn ellipsoid(a: f64, b: f64, c: f64, k: u32) -> Mesh {
    icosphere(k).map(|u| Vector3::new(a * u.x, b * u.y, c * u.z))
}

/// A standard normal draw (Box–Muller).
fn normal(rng: &mut Pcg64) -> f64 {
    let u1: f64 = 1.0 - rng.gen::<f64>(); // (0, 1]
    let u2: f64 = rng.gen();
    (-2.0 * u1.ln()).sqrt() * (2.0 * PI * u2).cos()
}

/// Uniformly random rotation (Shoemake's method from three uniforms).
fn random_rotation(rng: &mut Pcg64) -> UnitQuaternion<f64> {
    let (u1, u2, u3): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
    let (s1, s2) = ((1.0 - u1).sqrt(), u1.sqrt());
    let q = Quaternion::new(
        s2 * (2.0 * PI * u3).cos(),
        s1 * (2.0 * PI * u2).sin(),
        s1 * (2.0 * PI * u2).cos(),
        s2 * (2.0 * PI * u3).sin(),
    );
    UnitQuaternion::from_quaternion(q)
}

/// `Σ_{l=2..lmax} Σ_m c_lm Y_lm(u)` with orthonormal real spherical harmonics, the coefficients
/// ordered by degree, then `m = −l..l`.
fn harmonic_sum(u: &Vector3<f64>, lmax: usize, coeffs: &[f64]) -> f64 {
    let x = u.z.clamp(-1.0, 1.0); // cos θ
    let phi = u.y.atan2(u.x);
    let p = legendre_table(lmax, x);
    let mut sum = 0.0;
    let mut k = 0;
    for (l, pl) in p.iter().enumerate().skip(2) {
        for m in -(l as i64)..=(l as i64) {
            let am = m.unsigned_abs() as usize;
            let norm = ((2 * l + 1) as f64 / (4.0 * PI) * factorial_ratio(l - am, l + am)).sqrt();
            let y = match m.cmp(&0) {
                std::cmp::Ordering::Equal => norm * pl[0],
                std::cmp::Ordering::Greater => {
                    std::f64::consts::SQRT_2 * norm * pl[am] * (am as f64 * phi).cos()
                }
                std::cmp::Ordering::Less => {
                    std::f64::consts::SQRT_2 * norm * pl[am] * (am as f64 * phi).sin()
                }
            };
            sum += coeffs[k] * y;
            k += 1;
        }
    }
    sum
}

/// `(a)! / (b)!` for `a ≤ b ≤ 2·lmax` (small: f64 is exact enough).
fn factorial_ratio(a: usize, b: usize) -> f64 {
    ((a + 1)..=b).fold(1.0, |acc, i| acc / i as f64)
}

/// Associated Legendre functions `P_l^m(x)` (Condon–Shortley phase), `p[l][m]`, `m ≤ l ≤ lmax`,
/// by the standard three-term recursion in `l`.
fn legendre_table(lmax: usize, x: f64) -> Vec<Vec<f64>> {
    let mut p = vec![vec![0.0; lmax + 1]; lmax + 1];
    let s = (1.0 - x * x).max(0.0).sqrt();
    let mut pmm = 1.0;
    for m in 0..=lmax {
        if m > 0 {
            pmm *= -((2 * m - 1) as f64) * s;
        }
        p[m][m] = pmm;
        if m < lmax {
            p[m + 1][m] = x * (2 * m + 1) as f64 * pmm;
        }
        for l in (m + 2)..=lmax {
            p[l][m] = ((2 * l - 1) as f64 * x * p[l - 1][m] - (l + m - 1) as f64 * p[l - 2][m])
                / (l - m) as f64;
        }
    }
    p
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn icosphere_counts_and_validity() {
        for k in 0..4 {
            let m = icosphere(k);
            assert_eq!(m.triangles.len(), 20 * 4usize.pow(k));
            assert_eq!(m.vertices.len(), 10 * 4usize.pow(k) + 2);
            m.validate("icosphere").unwrap();
        }
    }

    #[test]
    fn harmonics_are_orthonormal_on_the_sphere() {
        // Quadrature on a fine icosphere: each vertex weighted by a third of its facets' areas.
        let s = icosphere(5);
        let mut wv = vec![0.0; s.vertices.len()];
        for t in 0..s.triangles.len() {
            let [a, b, c] = s.corners(t);
            let area = 0.5 * (b - a).cross(&(c - a)).norm();
            for &i in &s.triangles[t] {
                wv[i as usize] += area / 3.0;
            }
        }
        let total: f64 = wv.iter().sum();
        wv.iter_mut().for_each(|w| *w *= 4.0 * PI / total);
        let lmax = 4;
        let n = (2..=lmax).map(|l| 2 * l + 1).sum::<usize>();
        let basis: Vec<Vec<f64>> = (0..n)
            .map(|i| {
                let mut c = vec![0.0; n];
                c[i] = 1.0;
                s.vertices
                    .iter()
                    .map(|u| harmonic_sum(u, lmax, &c))
                    .collect()
            })
            .collect();
        for i in 0..n {
            for j in 0..n {
                let dot: f64 = basis[i]
                    .iter()
                    .zip(&basis[j])
                    .zip(&wv)
                    .map(|((a, b), w)| a * b * w)
                    .sum();
                let want = if i == j { 1.0 } else { 0.0 };
                // The vertex quadrature on a 10242-vertex icosphere integrates products of degree
                // ≤ 8 to ~1e-3 (measured below 2e-3); 1e-2 still catches a wrong normalisation
                // (a factor √2 or 2) or a wrong Legendre recursion, which give errors ≥ 0.4.
                assert!((dot - want).abs() < 1e-2, "<Y{i}, Y{j}> = {dot}");
            }
        }
    }

    #[test]
    fn grains_are_valid_star_shaped_and_sized() {
        let p = GrainParams::default();
        let mut rng = Pcg64::seed_from_u64(7);
        for i in 0..10 {
            let m = grain(&mut rng, &p);
            m.validate(&format!("grain {i}")).unwrap();
            let d = equivalent_diameter(m.signed_volume());
            // Scaled exactly to the drawn diameter: round-off only.
            assert!(
                d > 0.9e-3 * (1.0 - 1e-12) && d < 2.1e-3 * (1.0 + 1e-12),
                "{d}"
            );
            // Rotation and scaling about the origin keep the radial-graph property.
            assert!(is_radial_graph(&m), "grain {i} folds a facet");
        }
    }
}
