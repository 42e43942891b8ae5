//! What can go wrong when reading, checking or packing a grain shape.
//!
//! Every message names where the shape came from (`origin`: the STL file, or the procedural grain's
//! name), what is wrong and, where it helps, where (facet number in file order, counted from 1;
//! an edge by its two end points in the file's own units) and what was expected.

use std::path::PathBuf;

use crate::io::atomic::IoError;

/// A failure of the shape module. Bad input gives one of these, never a panic.
#[derive(Debug, thiserror::Error)]
pub enum ShapeError {
    /// The file could not be opened or read.
    #[error("cannot read '{}': {source}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// The OS error.
        source: std::io::Error,
    },
    /// An output or cache file could not be written.
    #[error(transparent)]
    Write(#[from] IoError),
    /// A VTK output file could not be written.
    #[error(transparent)]
    Vtk(#[from] crate::io::vtk::VtkError),
    /// A plot could not be written.
    #[error(transparent)]
    Plot(#[from] crate::io::plot::PlotError),
    /// The file has no bytes, or no triangles.
    #[error("{origin}: {what}; expected a closed triangle mesh of one grain")]
    Empty {
        /// The file or grain.
        origin: String,
        /// "the file is empty" or "no triangles".
        what: String,
    },
    /// A binary STL whose length does not match its triangle count.
    #[error(
        "{origin}: truncated binary STL: the header announces {triangles} triangles, i.e. \
         84 + 50 × {triangles} = {expected} bytes, but the file has {actual} bytes"
    )]
    Truncated {
        /// The file.
        origin: String,
        /// Triangle count in the header.
        triangles: u64,
        /// Expected file length, bytes.
        expected: u64,
        /// Actual file length, bytes.
        actual: u64,
    },
    /// Text that is not an ASCII STL, or a syntax error inside one.
    #[error("{origin}: line {line}: {message}")]
    Parse {
        /// The file.
        origin: String,
        /// Line number, from 1.
        line: usize,
        /// What was found and what was expected.
        message: String,
    },
    /// A coordinate is NaN or infinite.
    #[error("{origin}: facet {facet}, vertex {vertex}: coordinate {value} is not a finite number")]
    NonFinite {
        /// The file or grain.
        origin: String,
        /// Facet number in file order, from 1.
        facet: usize,
        /// Vertex within the facet, 1–3.
        vertex: usize,
        /// The offending value.
        value: f64,
    },
    /// A facet refers to a vertex that does not exist (meshes built in code only).
    #[error(
        "{origin}: facet {facet} refers to vertex {index}, but the mesh has {vertices} vertices"
    )]
    BadIndex {
        /// The grain.
        origin: String,
        /// Facet number, from 1.
        facet: usize,
        /// The vertex index used.
        index: u32,
        /// Number of vertices.
        vertices: usize,
    },
    /// A facet of (nearly) zero area: two corners coincide or the three are collinear.
    #[error(
        "{origin}: facet {facet} is degenerate (area {area:.3e}, {ratio:.1e} of its longest edge \
         squared; at least {min_ratio:.0e} expected): its corners {corners} coincide or are collinear"
    )]
    Degenerate {
        /// The file or grain.
        origin: String,
        /// Facet number, from 1.
        facet: usize,
        /// Its area, in the file's units squared.
        area: f64,
        /// Area over the longest edge squared.
        ratio: f64,
        /// The smallest accepted ratio.
        min_ratio: f64,
        /// The three corners, formatted.
        corners: String,
    },
    /// Not a closed surface: some edge is used by one facet (a hole) or by more than two.
    #[error(
        "{origin}: the surface is not closed: {open} open edge(s) used by one facet and {shared} \
         edge(s) used by more than two facets (every edge must be shared by exactly two); \
         e.g. edge {edge} of facet {facet}"
    )]
    NotClosed {
        /// The file or grain.
        origin: String,
        /// Edges used by exactly one facet.
        open: usize,
        /// Edges used by three or more facets.
        shared: usize,
        /// One offending edge, formatted.
        edge: String,
        /// A facet holding it, from 1.
        facet: usize,
    },
    /// Two facets run along a shared edge in the same direction: one of them is flipped.
    #[error(
        "{origin}: inconsistent orientation: facets {first} and {second} both run along edge \
         {edge} in the same direction (neighbouring facets must traverse a shared edge in \
         opposite directions); one of them is flipped"
    )]
    Inconsistent {
        /// The file or grain.
        origin: String,
        /// First facet, from 1.
        first: usize,
        /// Second facet, from 1.
        second: usize,
        /// The edge, formatted.
        edge: String,
    },
    /// More than one closed shell: a grain must be one connected surface.
    #[error(
        "{origin}: the mesh has {shells} disconnected shells (sizes {sizes} facets); one grain \
         must be one closed surface"
    )]
    Disconnected {
        /// The file or grain.
        origin: String,
        /// Number of shells.
        shells: usize,
        /// Facet counts of the shells, formatted.
        sizes: String,
    },
    /// The enclosed volume is not positive.
    #[error("{origin}: {what} (signed volume {volume:.4e} in file units cubed); {expected}")]
    NonPositiveVolume {
        /// The file or grain.
        origin: String,
        /// "the mesh is inside out" or "the mesh encloses no volume".
        what: String,
        /// The signed volume.
        volume: f64,
        /// What to do.
        expected: String,
    },
    /// A parameter out of its range.
    #[error("parameter {name} = {value}: expected {expected}")]
    Parameter {
        /// The parameter.
        name: String,
        /// The value given.
        value: String,
        /// Its range.
        expected: String,
    },
    /// The convex hull of the vertices could not be built.
    #[error("{origin}: the convex hull of the vertices could not be built (are they coplanar?)")]
    Hull {
        /// The file or grain.
        origin: String,
    },
    /// Bubble packing found no inscribed sphere (a mesh without any smooth vertex).
    #[error("{origin}: bubble packing found no inscribed sphere: {why}")]
    Packing {
        /// The file or grain.
        origin: String,
        /// Why.
        why: String,
    },
}

impl ShapeError {
    /// A [`ShapeError::Parameter`].
    pub fn parameter(name: &str, value: impl std::fmt::Display, expected: &str) -> Self {
        ShapeError::Parameter {
            name: name.to_string(),
            value: value.to_string(),
            expected: expected.to_string(),
        }
    }
}
