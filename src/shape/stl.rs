//! STL files: reading (ASCII and binary) into a checked [`Mesh`], writing binary STL.
//!
//! **Units.** STL has none. A file's coordinates are multiplied by `scale`, metres per file unit,
//! when read and divided by it when written. The default [`DEFAULT_SCALE`] = 1e-3 reads files
//! drawn in millimetres, the habit for sand grains (0.9–2.1 mm).
//!
//! **Which format.** A file whose length is exactly `84 + 50 n` bytes, `n` the little-endian
//! count at byte 80, is binary, even when its 80-byte header starts with `solid` (many binary
//! exporters write that; the `stl_io` crate, which parses both formats here, would then try ASCII,
//! so its header is blanked before parsing). Otherwise a file starting with `solid` is ASCII;
//! other text is refused as "not an STL"; other bytes of at least 84 bytes are a binary STL of the
//! wrong length (truncated when shorter than announced).
//!
//! **Checks** (each a [`ShapeError`] naming the file): empty file, truncated binary, ASCII syntax
//! (line of the facet where it failed), non-finite coordinates (facet and corner), then, after
//! welding corners closer than [`super::mesh::WELD_TOLERANCE`] of the mesh size, everything
//! [`Mesh::validate`] checks. Facet numbers count from 1 in file order.

use std::io::Cursor;
use std::path::Path;

use nalgebra::Vector3;

use super::error::ShapeError;
use super::mesh::Mesh;
use crate::io::atomic::write_atomic;

/// Metres per file unit when none is given: files in millimetres.
pub const DEFAULT_SCALE: f64 = 1e-3;

/// Reads and checks the STL file `path`, coordinates times `scale` (metres per file unit).
pub fn read_stl(path: &Path, scale: f64) -> Result<Mesh, ShapeError> {
    check_scale(scale)?;
    let bytes = std::fs::read(path).map_err(|source| ShapeError::Read {
        path: path.to_path_buf(),
        source,
    })?;
    let origin = format!("'{}'", path.display());
    let mesh = parse_stl(&bytes, &origin)?;
    Ok(mesh.map(|v| v * scale))
}

/// Parses and checks STL bytes, coordinates in the file's own units. `origin` names the source in
/// error messages.
pub fn parse_stl(bytes: &[u8], origin: &str) -> Result<Mesh, ShapeError> {
    if bytes.is_empty() {
        return Err(ShapeError::Empty {
            origin: origin.to_string(),
            what: "the file is empty".into(),
        });
    }
    let soup = if is_binary_layout(bytes) {
        parse_binary(bytes, origin)?
    } else if starts_with_solid(bytes) {
        parse_ascii(bytes, origin)?
    } else if looks_like_text(bytes) || bytes.len() < 84 {
        return Err(ShapeError::Parse {
            origin: origin.to_string(),
            line: 1,
            message: "not an STL file: an ASCII STL starts with 'solid', a binary STL has \
                      84 + 50 × (triangle count) bytes"
                .into(),
        });
    } else {
        let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
        let expected = 84 + 50 * n;
        let actual = bytes.len() as u64;
        if actual < expected {
            return Err(ShapeError::Truncated {
                origin: origin.to_string(),
                triangles: n,
                expected,
                actual,
            });
        }
        return Err(ShapeError::Parse {
            origin: origin.to_string(),
            line: 1,
            message: format!(
                "binary STL with {} bytes after its {n} announced triangles (expected exactly \
                 84 + 50 × {n} = {expected} bytes)",
                actual - expected
            ),
        });
    };
    if soup.is_empty() {
        return Err(ShapeError::Empty {
            origin: origin.to_string(),
            what: "the file holds no facets".into(),
        });
    }
    for (t, tri) in soup.iter().enumerate() {
        for (k, p) in tri.iter().enumerate() {
            if let Some(&value) = p.iter().find(|x| !x.is_finite()) {
                return Err(ShapeError::NonFinite {
                    origin: origin.to_string(),
                    facet: t + 1,
                    vertex: k + 1,
                    value,
                });
            }
        }
    }
    let mesh = Mesh::from_soup(&soup);
    mesh.validate(origin)?;
    Ok(mesh)
}

/// Binary STL bytes of `mesh` (metres) in file units of `scale` metres, with `header` (cut to 80
/// bytes) in the header. Facet normals are written from the corners.
pub fn stl_bytes(mesh: &Mesh, scale: f64, header: &str) -> Vec<u8> {
    let tris: Vec<stl_io::Triangle> = (0..mesh.triangles.len())
        .map(|t| {
            let c = mesh.corners(t).map(|p| p / scale);
            let n = (c[1] - c[0])
                .cross(&(c[2] - c[0]))
                .try_normalize(0.0)
                .unwrap_or_else(Vector3::zeros);
            let f = |p: Vector3<f64>| stl_io::Vector::new([p.x as f32, p.y as f32, p.z as f32]);
            stl_io::Triangle {
                normal: f(n),
                vertices: [f(c[0]), f(c[1]), f(c[2])],
            }
        })
        .collect();
    let mut out = Vec::with_capacity(84 + 50 * tris.len());
    // Writing into a Vec cannot fail.
    let _ = stl_io::write_stl(&mut out, tris.iter());
    let h = header.as_bytes();
    let k = h.len().min(80);
    out[..k].copy_from_slice(&h[..k]);
    out
}

/// Writes `mesh` (metres) as a binary STL in file units of `scale` metres, atomically.
pub fn write_stl(path: &Path, mesh: &Mesh, scale: f64, header: &str) -> Result<(), ShapeError> {
    check_scale(scale)?;
    write_atomic(path, &stl_bytes(mesh, scale, header))?;
    Ok(())
}

/// ASCII STL text of `mesh` (metres) in file units of `scale` metres (for tests and hand-made
/// files; the library writes binary).
pub fn ascii_stl(mesh: &Mesh, scale: f64, name: &str) -> String {
    let mut s = format!("solid {name}\n");
    for t in 0..mesh.triangles.len() {
        let c = mesh.corners(t).map(|p| p / scale);
        let n = (c[1] - c[0])
            .cross(&(c[2] - c[0]))
            .try_normalize(0.0)
            .unwrap_or_else(Vector3::zeros);
        s.push_str(&format!(
            "  facet normal {:e} {:e} {:e}\n    outer loop\n",
            n.x, n.y, n.z
        ));
        for p in c {
            s.push_str(&format!("      vertex {:e} {:e} {:e}\n", p.x, p.y, p.z));
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str(&format!("endsolid {name}\n"));
    s
}

fn check_scale(scale: f64) -> Result<(), ShapeError> {
    if !(scale.is_finite() && scale > 0.0) {
        return Err(ShapeError::parameter(
            "scale",
            scale,
            "a finite number > 0 of metres per STL file unit (1e-3 for files in mm)",
        ));
    }
    Ok(())
}

fn is_binary_layout(bytes: &[u8]) -> bool {
    if bytes.len() < 84 {
        return false;
    }
    let n = u32::from_le_bytes([bytes[80], bytes[81], bytes[82], bytes[83]]) as u64;
    bytes.len() as u64 == 84 + 50 * n
}

fn starts_with_solid(bytes: &[u8]) -> bool {
    let start = bytes
        .iter()
        .position(|b| !b.is_ascii_whitespace())
        .unwrap_or(bytes.len());
    bytes[start..].starts_with(b"solid")
}

/// Valid UTF-8 without control characters other than whitespace.
fn looks_like_text(bytes: &[u8]) -> bool {
    std::str::from_utf8(bytes)
        .map(|s| s.chars().all(|c| !c.is_control() || c.is_whitespace()))
        .unwrap_or(false)
}

fn to_soup(t: &stl_io::Triangle) -> [Vector3<f64>; 3] {
    t.vertices
        .map(|v| Vector3::new(v.0[0] as f64, v.0[1] as f64, v.0[2] as f64))
}

fn parse_binary(bytes: &[u8], origin: &str) -> Result<Vec<[Vector3<f64>; 3]>, ShapeError> {
    let mut data = bytes.to_vec();
    data[..80].fill(0); // see the module docs: a header starting with "solid" misleads stl_io
    let mut cursor = Cursor::new(data);
    let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| ShapeError::Parse {
        origin: origin.to_string(),
        line: 1,
        message: format!("binary STL header: {e}"),
    })?;
    let mut soup = Vec::new();
    for (t, tri) in reader.enumerate() {
        let tri = tri.map_err(|e| ShapeError::Parse {
            origin: origin.to_string(),
            line: 1,
            message: format!("binary facet {}: {e}", t + 1),
        })?;
        soup.push(to_soup(&tri));
    }
    Ok(soup)
}

fn parse_ascii(bytes: &[u8], origin: &str) -> Result<Vec<[Vector3<f64>; 3]>, ShapeError> {
    let text = std::str::from_utf8(bytes).map_err(|e| ShapeError::Parse {
        origin: origin.to_string(),
        line: 1 + bytes[..e.valid_up_to()]
            .iter()
            .filter(|&&b| b == b'\n')
            .count(),
        message: "an ASCII STL starts with 'solid' but this one is not valid UTF-8 text \
                  (a binary STL of the wrong length?)"
            .into(),
    })?;
    // stl_io wants "solid " with a space; "solid" alone on the first line is common.
    let trimmed = text.trim_start();
    let (first, rest) = trimmed.split_once('\n').unwrap_or((trimmed, ""));
    let lead_lines = text.len() - trimmed.len();
    let lead_lines = text[..lead_lines].matches('\n').count();
    let normalised = if first.trim_end() == "solid" {
        format!("solid \n{rest}")
    } else {
        format!("{first}\n{rest}")
    };
    let mut cursor = Cursor::new(normalised.as_bytes());
    let line_of_facet = |k: usize| -> usize {
        // Line (from 1, in the original file) of the k-th "facet" keyword (k from 0), or the
        // last line if there are fewer.
        let mut seen = 0;
        for (i, l) in trimmed.lines().enumerate() {
            if l.trim_start().starts_with("facet") {
                if seen == k {
                    return lead_lines + i + 1;
                }
                seen += 1;
            }
        }
        lead_lines + trimmed.lines().count().max(1)
    };
    let reader = stl_io::create_stl_reader(&mut cursor).map_err(|e| ShapeError::Parse {
        origin: origin.to_string(),
        line: lead_lines + 1,
        message: format!("ASCII STL: {e}"),
    })?;
    let mut soup = Vec::new();
    for (t, tri) in reader.enumerate() {
        let tri = tri.map_err(|e| ShapeError::Parse {
            origin: origin.to_string(),
            line: line_of_facet(t),
            message: format!(
                "ASCII STL facet {} (the facet starting on this line): {e}; expected \
                 'facet normal nx ny nz', 'outer loop', three 'vertex x y z', 'endloop', \
                 'endfacet', and 'endsolid' at the end",
                t + 1
            ),
        })?;
        soup.push(to_soup(&tri));
    }
    Ok(soup)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cube() -> Mesh {
        // Unit cube, 12 outward facets.
        let v: Vec<Vector3<f64>> = (0..8)
            .map(|i| Vector3::new((i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64))
            .collect();
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        let mut t = Vec::new();
        for q in quads {
            t.push([q[0], q[1], q[2]]);
            t.push([q[0], q[2], q[3]]);
        }
        Mesh {
            vertices: v,
            triangles: t,
        }
    }

    #[test]
    fn binary_with_solid_header_is_read_as_binary() {
        let m = cube();
        m.validate("cube").unwrap();
        let b = stl_bytes(&m, 1.0, "solid cube written as binary");
        let r = parse_stl(&b, "mem").unwrap();
        assert_eq!(r.triangles.len(), 12);
        assert_eq!(r.vertices.len(), 8);
        // f32 storage of small integers is exact.
        assert!((r.signed_volume() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn ascii_with_bare_solid_line() {
        let text = ascii_stl(&cube(), 1.0, "x").replacen("solid x", "solid", 1);
        let r = parse_stl(text.as_bytes(), "mem").unwrap();
        assert_eq!(r.vertices.len(), 8);
    }

    #[test]
    fn ascii_syntax_error_names_the_facet_line() {
        let text = ascii_stl(&cube(), 1.0, "x").replacen("endloop", "endlop", 2);
        let e = parse_stl(text.as_bytes(), "mem").unwrap_err();
        // Facet 1 starts on line 2; each facet takes 7 lines; the typo hits facet 1 first.
        assert!(matches!(e, ShapeError::Parse { line: 2, .. }), "{e}");
    }
}
