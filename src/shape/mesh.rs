//! A closed triangle surface of one grain: vertices, facets, welding and the validity checks.
//!
//! Orientation convention (that of STL): the corners of each facet run counter-clockwise seen
//! from outside, so `(b − a) × (c − a)` points out of the solid and the signed volume
//! `Σ a · (b × c) / 6` is positive.
//!
//! [`Mesh::validate`] checks, in this order, and stops at the first failure:
//! 1. at least one facet; every coordinate finite; every index in range;
//! 2. no degenerate facet: area ≥ [`MIN_AREA_RATIO`] × (longest edge)²;
//! 3. closed: every undirected edge used by exactly two facets;
//! 4. consistently oriented: no directed edge used twice;
//! 5. one shell (facets connected through shared edges);
//! 6. positive enclosed volume (negative: inside out).

use std::collections::HashMap;

use nalgebra::Vector3;

use super::error::ShapeError;

/// Smallest accepted facet area relative to its longest edge squared. An equilateral facet has
/// √3/4 ≈ 0.43; a facet with three collinear corners stored as f32 (the STL format) comes out near
/// 1e-7 from rounding alone, so 1e-6 separates round-off slivers from real facets by a factor ten
/// while accepting facets as thin as 1 : 500 000.
pub const MIN_AREA_RATIO: f64 = 1e-6;

/// Welding tolerance relative to the bounding-box diagonal: corners closer than this are one vertex.
/// STL stores f32 (relative precision 6e-8), so copies of one corner written by different facets
/// agree to ~1e-7 of the mesh size; real edges of a grain mesh are ~1e-2 of it.
pub const WELD_TOLERANCE: f64 = 1e-6;

/// A triangle surface. Units are those of the caller (metres inside the code).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Mesh {
    /// Vertex positions.
    pub vertices: Vec<Vector3<f64>>,
    /// Facets: three vertex indices, counter-clockwise seen from outside.
    pub triangles: Vec<[u32; 3]>,
}

impl Mesh {
    /// Builds a mesh from a triangle soup (three corners per facet, in order), merging corners
    /// closer than [`WELD_TOLERANCE`] × the bounding-box diagonal. Facet order is kept, so facet
    /// `k` of the soup is facet `k` of the mesh. Vertices are numbered in order of first use.
    pub fn from_soup(soup: &[[Vector3<f64>; 3]]) -> Mesh {
        let (lo, hi) = bounds(soup.iter().flatten());
        let diag = (hi - lo).norm();
        let tol = WELD_TOLERANCE * diag;
        let mut vertices: Vec<Vector3<f64>> = Vec::new();
        let mut triangles = Vec::with_capacity(soup.len());
        if tol <= 0.0 || !tol.is_finite() {
            // All corners equal (or non-finite): no welding possible beyond exact equality.
            for t in soup {
                let base = vertices.len() as u32;
                vertices.extend_from_slice(t);
                triangles.push([base, base + 1, base + 2]);
            }
            return Mesh {
                vertices,
                triangles,
            };
        }
        // Hash grid with cells of the tolerance: a match lies in one of the 27 cells around.
        let mut grid: HashMap<[i64; 3], Vec<u32>> = HashMap::new();
        let cell = |p: &Vector3<f64>| -> [i64; 3] {
            let q = (p - lo) / tol;
            [q.x.floor() as i64, q.y.floor() as i64, q.z.floor() as i64]
        };
        for t in soup {
            let mut idx = [0u32; 3];
            for (k, p) in t.iter().enumerate() {
                let c = cell(p);
                let mut found = None;
                for dx in -1..=1 {
                    for dy in -1..=1 {
                        for dz in -1..=1 {
                            if let Some(list) = grid.get(&[c[0] + dx, c[1] + dy, c[2] + dz]) {
                                // The earliest vertex within tolerance wins: independent of
                                // the hash map's iteration order.
                                for &i in list {
                                    if (vertices[i as usize] - p).norm() <= tol
                                        && found.is_none_or(|f| i < f)
                                    {
                                        found = Some(i);
                                    }
                                }
                            }
                        }
                    }
                }
                idx[k] = match found {
                    Some(i) => i,
                    None => {
                        let i = vertices.len() as u32;
                        vertices.push(*p);
                        grid.entry(c).or_default().push(i);
                        i
                    }
                };
            }
            triangles.push(idx);
        }
        Mesh {
            vertices,
            triangles,
        }
    }

    /// The three corners of facet `t`.
    pub fn corners(&self, t: usize) -> [Vector3<f64>; 3] {
        let [a, b, c] = self.triangles[t];
        [
            self.vertices[a as usize],
            self.vertices[b as usize],
            self.vertices[c as usize],
        ]
    }

    /// Signed enclosed volume `Σ a · (b × c) / 6` (positive for an outward-oriented closed
    /// surface), taken about the bounding-box centre to limit round-off.
    pub fn signed_volume(&self) -> f64 {
        let o = self.bbox_centre();
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                (a - o).dot(&(b - o).cross(&(c - o)))
            })
            .sum::<f64>()
            / 6.0
    }

    /// Surface area.
    pub fn area(&self) -> f64 {
        (0..self.triangles.len())
            .map(|t| {
                let [a, b, c] = self.corners(t);
                0.5 * (b - a).cross(&(c - a)).norm()
            })
            .sum()
    }

    /// Lower and upper corners of the axis-aligned bounding box.
    pub fn bbox(&self) -> (Vector3<f64>, Vector3<f64>) {
        bounds(self.vertices.iter())
    }

    /// Centre of the bounding box.
    pub fn bbox_centre(&self) -> Vector3<f64> {
        let (lo, hi) = self.bbox();
        (lo + hi) * 0.5
    }

    /// Outward unit normal at each vertex: the facet normals weighted by the facet's angle at the
    /// vertex (the angle-weighted pseudo-normal of Bærentzen & Aanæs, 2005, which is
    /// independent of how the surface around the vertex is cut into facets).
    pub fn vertex_normals(&self) -> Vec<Vector3<f64>> {
        let mut n = vec![Vector3::zeros(); self.vertices.len()];
        for t in 0..self.triangles.len() {
            let p = self.corners(t);
            let Some(face) = (p[1] - p[0]).cross(&(p[2] - p[0])).try_normalize(0.0) else {
                continue;
            };
            for k in 0..3 {
                let e1 = p[(k + 1) % 3] - p[k];
                let e2 = p[(k + 2) % 3] - p[k];
                n[self.triangles[t][k] as usize] += face * e1.angle(&e2);
            }
        }
        n.into_iter()
            .map(|v| v.try_normalize(0.0).unwrap_or_else(Vector3::z))
            .collect()
    }

    /// The mesh with every vertex mapped by `f`.
    pub fn map(&self, f: impl Fn(&Vector3<f64>) -> Vector3<f64>) -> Mesh {
        Mesh {
            vertices: self.vertices.iter().map(f).collect(),
            triangles: self.triangles.clone(),
        }
    }

    /// The mesh with every facet's orientation reversed (inside out).
    pub fn flipped(&self) -> Mesh {
        Mesh {
            vertices: self.vertices.clone(),
            triangles: self.triangles.iter().map(|&[a, b, c]| [a, c, b]).collect(),
        }
    }

    /// Checks that the mesh is one closed, consistently and outward oriented surface without
    /// degenerate facets (the list in the module docs). `origin` names the file or grain in the
    /// error message.
    pub fn validate(&self, origin: &str) -> Result<(), ShapeError> {
        let origin_s = || origin.to_string();
        if self.triangles.is_empty() {
            return Err(ShapeError::Empty {
                origin: origin_s(),
                what: "no triangles".into(),
            });
        }
        for (t, tri) in self.triangles.iter().enumerate() {
            for (k, &i) in tri.iter().enumerate() {
                let Some(p) = self.vertices.get(i as usize) else {
                    return Err(ShapeError::BadIndex {
                        origin: origin_s(),
                        facet: t + 1,
                        index: i,
                        vertices: self.vertices.len(),
                    });
                };
                if let Some(&value) = p.iter().find(|x| !x.is_finite()) {
                    return Err(ShapeError::NonFinite {
                        origin: origin_s(),
                        facet: t + 1,
                        vertex: k + 1,
                        value,
                    });
                }
            }
        }
        for t in 0..self.triangles.len() {
            let p = self.corners(t);
            let area = 0.5 * (p[1] - p[0]).cross(&(p[2] - p[0])).norm();
            let longest = (0..3)
                .map(|k| (p[(k + 1) % 3] - p[k]).norm_squared())
                .fold(0.0, f64::max);
            let ratio = if longest > 0.0 { area / longest } else { 0.0 };
            if ratio < MIN_AREA_RATIO {
                return Err(ShapeError::Degenerate {
                    origin: origin_s(),
                    facet: t + 1,
                    area,
                    ratio,
                    min_ratio: MIN_AREA_RATIO,
                    corners: format!(
                        "{}, {}, {}",
                        fmt_point(&p[0]),
                        fmt_point(&p[1]),
                        fmt_point(&p[2])
                    ),
                });
            }
        }
        // Undirected edge -> facets using it; directed edge -> facet using it.
        let mut undirected: HashMap<(u32, u32), Vec<usize>> = HashMap::new();
        for (t, tri) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                undirected.entry((a.min(b), a.max(b))).or_default().push(t);
            }
        }
        let (mut open, mut shared) = (0usize, 0usize);
        let mut example: Option<((u32, u32), usize)> = None;
        for (&e, facets) in &undirected {
            if facets.len() != 2 {
                if facets.len() == 1 {
                    open += 1;
                } else {
                    shared += 1;
                }
                // Report the edge of the lowest facet, so the message does not depend on the
                // hash map's order.
                let f = facets[0];
                if example.is_none_or(|(ex, g)| (f, e) < (g, ex)) {
                    example = Some((e, f));
                }
            }
        }
        if let Some((e, f)) = example {
            return Err(ShapeError::NotClosed {
                origin: origin_s(),
                open,
                shared,
                edge: self.fmt_edge(e),
                facet: f + 1,
            });
        }
        let mut directed: HashMap<(u32, u32), usize> = HashMap::new();
        for (t, tri) in self.triangles.iter().enumerate() {
            for k in 0..3 {
                let e = (tri[k], tri[(k + 1) % 3]);
                if let Some(&first) = directed.get(&e) {
                    return Err(ShapeError::Inconsistent {
                        origin: origin_s(),
                        first: first + 1,
                        second: t + 1,
                        edge: self.fmt_edge(e),
                    });
                }
                directed.insert(e, t);
            }
        }
        let shells = self.shells(&undirected);
        if shells.len() > 1 {
            return Err(ShapeError::Disconnected {
                origin: origin_s(),
                shells: shells.len(),
                sizes: shells
                    .iter()
                    .map(|s| s.to_string())
                    .collect::<Vec<_>>()
                    .join(", "),
            });
        }
        let volume = self.signed_volume();
        let (lo, hi) = self.bbox();
        // Round-off of the volume sum is ~1e-16 of diag³ per facet; 1e-12 diag³ is far below any
        // real grain (a sphere fills ~0.05 diag³) and far above round-off.
        let tiny = 1e-12 * (hi - lo).norm().powi(3);
        if volume < -tiny {
            return Err(ShapeError::NonPositiveVolume {
                origin: origin_s(),
                what: "the mesh is inside out: its facets run clockwise seen from outside".into(),
                volume,
                expected: "expected outward normals (counter-clockwise corners, the STL rule); \
                           reverse the orientation of every facet"
                    .into(),
            });
        }
        if volume <= tiny {
            return Err(ShapeError::NonPositiveVolume {
                origin: origin_s(),
                what: "the mesh encloses no volume".into(),
                volume,
                expected: "expected a solid grain".into(),
            });
        }
        Ok(())
    }

    /// Facet counts of the connected shells (facets joined through shared edges), largest first.
    fn shells(&self, undirected: &HashMap<(u32, u32), Vec<usize>>) -> Vec<usize> {
        let n = self.triangles.len();
        let mut parent: Vec<usize> = (0..n).collect();
        fn find(parent: &mut [usize], mut i: usize) -> usize {
            while parent[i] != i {
                parent[i] = parent[parent[i]];
                i = parent[i];
            }
            i
        }
        for facets in undirected.values() {
            for w in facets.windows(2) {
                let (a, b) = (find(&mut parent, w[0]), find(&mut parent, w[1]));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
        let mut count: HashMap<usize, usize> = HashMap::new();
        for i in 0..n {
            *count.entry(find(&mut parent, i)).or_default() += 1;
        }
        let mut sizes: Vec<usize> = count.into_values().collect();
        sizes.sort_unstable_by(|a, b| b.cmp(a));
        sizes
    }

    fn fmt_edge(&self, (a, b): (u32, u32)) -> String {
        format!(
            "{}–{}",
            fmt_point(&self.vertices[a as usize]),
            fmt_point(&self.vertices[b as usize])
        )
    }
}

/// `(x, y, z)` with 6 significant digits.
pub(crate) fn fmt_point(p: &Vector3<f64>) -> String {
    format!("({:.6e}, {:.6e}, {:.6e})", p.x, p.y, p.z)
}

/// Bounding box of finite points (non-finite ones are skipped; no points gives zeros).
fn bounds<'a>(points: impl Iterator<Item = &'a Vector3<f64>>) -> (Vector3<f64>, Vector3<f64>) {
    let mut lo = Vector3::repeat(f64::INFINITY);
    let mut hi = Vector3::repeat(f64::NEG_INFINITY);
    for p in points.filter(|p| p.iter().all(|x| x.is_finite())) {
        lo = lo.inf(p);
        hi = hi.sup(p);
    }
    if lo.x > hi.x {
        return (Vector3::zeros(), Vector3::zeros());
    }
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tetra() -> Mesh {
        Mesh {
            vertices: vec![
                Vector3::new(0.0, 0.0, 0.0),
                Vector3::new(1.0, 0.0, 0.0),
                Vector3::new(0.0, 1.0, 0.0),
                Vector3::new(0.0, 0.0, 1.0),
            ],
            triangles: vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]],
        }
    }

    #[test]
    fn tetrahedron_is_valid_with_volume_one_sixth() {
        let m = tetra();
        m.validate("tetra").unwrap();
        // Exact in binary floating point up to the rounding of a few products.
        assert!((m.signed_volume() - 1.0 / 6.0).abs() < 1e-15);
        assert!((m.flipped().signed_volume() + 1.0 / 6.0).abs() < 1e-15);
    }

    #[test]
    fn welding_merges_nearby_corners_only() {
        let m = tetra();
        let eps = Vector3::new(1e-9, 0.0, 0.0); // 1e-9 of a unit mesh: below the 1e-6 tolerance
        let soup: Vec<[Vector3<f64>; 3]> = (0..4)
            .map(|t| {
                let c = m.corners(t);
                if t % 2 == 0 {
                    c
                } else {
                    [c[0] + eps, c[1] - eps, c[2] + eps]
                }
            })
            .collect();
        let w = Mesh::from_soup(&soup);
        assert_eq!(w.vertices.len(), 4);
        w.validate("welded").unwrap();
        let far = Vector3::new(1e-4, 0.0, 0.0); // 1e-4: a hundred times the tolerance
        let mut soup2 = soup.clone();
        soup2[1][0] += far;
        assert_eq!(Mesh::from_soup(&soup2).vertices.len(), 5);
    }

    #[test]
    fn each_defect_gives_its_error() {
        let m = tetra();
        let e = m.flipped().validate("x").unwrap_err();
        assert!(matches!(e, ShapeError::NonPositiveVolume { .. }), "{e}");
        assert!(e.to_string().contains("inside out"), "{e}");
        let mut open = m.clone();
        open.triangles.pop();
        let e = open.validate("x").unwrap_err();
        assert!(
            matches!(
                e,
                ShapeError::NotClosed {
                    open: 3,
                    shared: 0,
                    ..
                }
            ),
            "{e}"
        );
        let mut one = m.clone();
        one.triangles[3] = [1, 3, 2];
        let e = one.validate("x").unwrap_err();
        assert!(matches!(e, ShapeError::Inconsistent { .. }), "{e}");
        let mut two = m.clone();
        let off = Vector3::new(5.0, 0.0, 0.0);
        two.vertices.extend(m.vertices.iter().map(|v| v + off));
        two.triangles
            .extend(m.triangles.iter().map(|t| [t[0] + 4, t[1] + 4, t[2] + 4]));
        let e = two.validate("x").unwrap_err();
        assert!(
            matches!(e, ShapeError::Disconnected { shells: 2, .. }),
            "{e}"
        );
    }
}
