//! ParaView output: VTK XML files (`.vtu` for spheres, `.vtp` for contacts, fibres and walls)
//! and `.pvd` collections that tie them to physical time.
//!
//! Files are built with the `vtkio` crate's XML model (binary inline data, base64, UInt64
//! headers, Float64 coordinates and fields) and written through [`crate::io::atomic`], so a
//! reader never sees a half-written file. One case is written by hand, see
//! [`write_points_vtu`]: vtkio 0.6 omits `NumberOfCells` when it is zero, and VTK then refuses
//! the whole `.vtu`.
//!
//! A typical output step:
//!
//! ```no_run
//! use sandrubber::io::vtk::{write_lines_vtp, write_points_vtu, Field, PvdSeries};
//! # fn main() -> Result<(), sandrubber::io::vtk::VtkError> {
//! let mut pvd = PvdSeries::new("runs/x/series.pvd".as_ref());
//! let centres = vec![[0.0, 0.0, 0.0], [1.0e-3, 0.0, 0.0]];
//! let radius = Field::Scalar { name: "radius".into(), values: vec![5e-4, 5e-4] };
//! write_points_vtu("runs/x/spheres_000000.vtu".as_ref(), &centres, &[radius])?;
//! pvd.add(0.0, 0, "spheres", "spheres_000000.vtu");
//! write_lines_vtp("runs/x/contacts_000000.vtp".as_ref(), &centres, &[vec![0, 1]], &[], &[])?;
//! pvd.add(0.0, 1, "contacts", "contacts_000000.vtp");
//! pvd.write()?; // rewrite after every output step: an interrupted run keeps a valid .pvd
//! # Ok(()) }
//! ```

use std::fmt;
use std::path::{Path, PathBuf};

use vtkio::model::{
    Attribute, Attributes, ByteOrder, CellType, Cells, DataArray, DataSet, ElementType, IOBuffer,
    PolyDataPiece, UnstructuredGridPiece, Version, VertexNumbers, Vtk,
};

use crate::io::atomic::{write_atomic, IoError};

/// One named data array attached to the points or cells of a VTK file.
#[derive(Debug, Clone, PartialEq)]
pub enum Field {
    /// One Float64 per point or cell (radius, normal force, ...).
    Scalar {
        /// Array name shown in ParaView.
        name: String,
        /// One value per point or cell.
        values: Vec<f64>,
    },
    /// Three Float64 components per point or cell (velocity, force, ...).
    Vector {
        /// Array name shown in ParaView.
        name: String,
        /// One vector per point or cell.
        values: Vec<[f64; 3]>,
    },
    /// One Int64 per point or cell (body id, clump id, material, ...).
    Int {
        /// Array name shown in ParaView.
        name: String,
        /// One value per point or cell.
        values: Vec<i64>,
    },
}

impl Field {
    /// A [`Field::Scalar`].
    pub fn scalar(name: impl Into<String>, values: Vec<f64>) -> Self {
        Field::Scalar {
            name: name.into(),
            values,
        }
    }

    /// A [`Field::Vector`].
    pub fn vector(name: impl Into<String>, values: Vec<[f64; 3]>) -> Self {
        Field::Vector {
            name: name.into(),
            values,
        }
    }

    /// A [`Field::Int`].
    pub fn int(name: impl Into<String>, values: Vec<i64>) -> Self {
        Field::Int {
            name: name.into(),
            values,
        }
    }

    /// The array name.
    pub fn name(&self) -> &str {
        match self {
            Field::Scalar { name, .. } | Field::Vector { name, .. } | Field::Int { name, .. } => {
                name
            }
        }
    }

    /// Number of tuples (points or cells covered).
    pub fn len(&self) -> usize {
        match self {
            Field::Scalar { values, .. } => values.len(),
            Field::Vector { values, .. } => values.len(),
            Field::Int { values, .. } => values.len(),
        }
    }

    /// True when the field has no tuples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Components per tuple: 1 or 3.
    pub fn num_components(&self) -> u32 {
        match self {
            Field::Vector { .. } => 3,
            Field::Scalar { .. } | Field::Int { .. } => 1,
        }
    }

    /// The VTK XML type name of the array.
    fn vtk_type(&self) -> &'static str {
        match self {
            Field::Int { .. } => "Int64",
            Field::Scalar { .. } | Field::Vector { .. } => "Float64",
        }
    }

    /// The vtkio attribute (vtkio escapes the name itself). Scalars and vectors are tagged so that the first of each becomes ParaView's active
    /// array; integer arrays are generic so an id never becomes the active scalar.
    fn to_attribute(&self) -> Attribute {
        let (elem, data) = match self {
            Field::Scalar { values, .. } => (
                ElementType::Scalars {
                    num_comp: 1,
                    lookup_table: None,
                },
                IOBuffer::F64(values.clone()),
            ),
            Field::Vector { values, .. } => (
                ElementType::Vectors,
                IOBuffer::F64(values.iter().flatten().copied().collect()),
            ),
            Field::Int { values, .. } => (ElementType::Generic(1), IOBuffer::I64(values.clone())),
        };
        Attribute::DataArray(DataArray {
            name: self.name().to_string(),
            elem,
            data,
        })
    }
}

/// Whether a field belongs to points or to cells.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldLocation {
    /// One tuple per point.
    Point,
    /// One tuple per cell (vertex, line, polygon).
    Cell,
}

impl fmt::Display for FieldLocation {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            FieldLocation::Point => "point",
            FieldLocation::Cell => "cell",
        })
    }
}

/// What is wrong with the data handed to a VTK writer.
#[derive(Debug, Clone, PartialEq)]
pub enum InvalidData {
    /// A field has a different number of tuples than there are points or cells.
    FieldLength {
        /// Field name.
        name: String,
        /// Point or cell field.
        location: FieldLocation,
        /// Number of points or cells.
        expected: usize,
        /// Number of tuples the field has.
        got: usize,
    },
    /// A field name is empty or contains control characters.
    FieldName {
        /// Field name as given.
        name: String,
        /// Point or cell field.
        location: FieldLocation,
    },
    /// Two fields of the same location share a name.
    DuplicateField {
        /// Field name.
        name: String,
        /// Point or cell field.
        location: FieldLocation,
    },
    /// A line has fewer than 2 points or a polygon fewer than 3.
    CellTooShort {
        /// "line" or "polygon".
        kind: &'static str,
        /// Index of the cell in the input slice.
        index: usize,
        /// Number of point indices it has.
        len: usize,
        /// Minimum number of point indices.
        min: usize,
    },
    /// A cell refers to a point index past the end of the point array.
    PointOutOfRange {
        /// "line" or "polygon".
        kind: &'static str,
        /// Index of the cell in the input slice.
        index: usize,
        /// The offending point index.
        point: u32,
        /// Number of points.
        num_points: usize,
    },
    /// More points or cells than a VTK XML piece can count (`u32`).
    TooLarge {
        /// "points" or "cells".
        what: &'static str,
        /// The count given.
        count: usize,
    },
    /// A `.pvd` time is NaN or infinite.
    NonFiniteTime {
        /// The data file of that entry.
        file: String,
        /// The time given.
        time: f64,
    },
    /// A `.pvd` entry has an empty file name.
    EmptyFileName {
        /// The time of that entry.
        time: f64,
    },
}

impl fmt::Display for InvalidData {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            InvalidData::FieldLength {
                name,
                location,
                expected,
                got,
            } => write!(
                f,
                "{location} field '{name}' has {got} values but there are {expected} {location}s"
            ),
            InvalidData::FieldName { name, location } => write!(
                f,
                "{location} field name {name:?} is empty or contains control characters"
            ),
            InvalidData::DuplicateField { name, location } => {
                write!(f, "{location} field '{name}' is given twice")
            }
            InvalidData::CellTooShort {
                kind,
                index,
                len,
                min,
            } => write!(
                f,
                "{kind} {index} has {len} point(s), a {kind} needs at least {min}"
            ),
            InvalidData::PointOutOfRange {
                kind,
                index,
                point,
                num_points,
            } => write!(
                f,
                "{kind} {index} refers to point {point}, but there are only {num_points} points"
            ),
            InvalidData::TooLarge { what, count } => {
                write!(f, "{count} {what} is more than a VTK XML piece can hold")
            }
            InvalidData::NonFiniteTime { file, time } => {
                write!(f, "time {time} of '{file}' is not finite")
            }
            InvalidData::EmptyFileName { time } => {
                write!(f, "the entry at time {time:e} has an empty file name")
            }
        }
    }
}

/// Failure to write a VTK or PVD file.
#[derive(Debug, thiserror::Error)]
pub enum VtkError {
    /// The input data is inconsistent; nothing was written.
    #[error("cannot write '{}': {problem}", path.display())]
    Invalid {
        /// The file that was to be written.
        path: PathBuf,
        /// What is wrong.
        problem: InvalidData,
    },
    /// vtkio could not serialise the data set.
    #[error("cannot write '{}': VTK XML encoding failed: {message}", path.display())]
    Encode {
        /// The file that was to be written.
        path: PathBuf,
        /// vtkio's error text.
        message: String,
    },
    /// The file could not be written (disk full, missing directory, ...).
    #[error(transparent)]
    Io(#[from] IoError),
}

impl VtkError {
    fn invalid(path: &Path, problem: InvalidData) -> Self {
        VtkError::Invalid {
            path: path.to_path_buf(),
            problem,
        }
    }
}

/// Escapes the five XML special characters for use in an attribute value.
fn xml_escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// Checks names and lengths of `fields` against `expected` tuples and returns the vtkio
/// attributes.
fn prepare_fields(
    path: &Path,
    location: FieldLocation,
    fields: &[Field],
    expected: usize,
) -> Result<Vec<Attribute>, VtkError> {
    let mut attributes = Vec::with_capacity(fields.len());
    for (i, field) in fields.iter().enumerate() {
        let name = field.name();
        if name.is_empty() || name.chars().any(char::is_control) {
            return Err(VtkError::invalid(
                path,
                InvalidData::FieldName {
                    name: name.to_string(),
                    location,
                },
            ));
        }
        if fields[..i].iter().any(|f| f.name() == name) {
            return Err(VtkError::invalid(
                path,
                InvalidData::DuplicateField {
                    name: name.to_string(),
                    location,
                },
            ));
        }
        if field.len() != expected {
            return Err(VtkError::invalid(
                path,
                InvalidData::FieldLength {
                    name: name.to_string(),
                    location,
                    expected,
                    got: field.len(),
                },
            ));
        }
        attributes.push(field.to_attribute());
    }
    Ok(attributes)
}

/// VTK XML pieces count points and cells in `u32` (vtkio panics past that).
fn check_count(path: &Path, what: &'static str, count: usize) -> Result<(), VtkError> {
    if u32::try_from(count).is_err() {
        return Err(VtkError::invalid(
            path,
            InvalidData::TooLarge { what, count },
        ));
    }
    Ok(())
}

/// Validates `cells` against `num_points` and flattens them into VTK XML connectivity and
/// offsets.
fn cell_topology(
    path: &Path,
    kind: &'static str,
    min: usize,
    cells: &[Vec<u32>],
    num_points: usize,
) -> Result<VertexNumbers, VtkError> {
    check_count(path, "cells", cells.len())?;
    let total: usize = cells.iter().map(Vec::len).sum();
    let mut connectivity = Vec::with_capacity(total);
    let mut offsets = Vec::with_capacity(cells.len());
    for (index, cell) in cells.iter().enumerate() {
        if cell.len() < min {
            return Err(VtkError::invalid(
                path,
                InvalidData::CellTooShort {
                    kind,
                    index,
                    len: cell.len(),
                    min,
                },
            ));
        }
        if let Some(&point) = cell.iter().find(|&&p| p as usize >= num_points) {
            return Err(VtkError::invalid(
                path,
                InvalidData::PointOutOfRange {
                    kind,
                    index,
                    point,
                    num_points,
                },
            ));
        }
        connectivity.extend(cell.iter().map(|&p| u64::from(p)));
        offsets.push(connectivity.len() as u64);
    }
    Ok(VertexNumbers::XML {
        connectivity,
        offsets,
    })
}

fn flatten(points: &[[f64; 3]]) -> IOBuffer {
    IOBuffer::F64(points.iter().flatten().copied().collect())
}

/// Serialises a data set with vtkio's XML writer (binary inline, little endian, UInt64 headers).
fn encode(path: &Path, data: DataSet) -> Result<Vec<u8>, VtkError> {
    let vtk = Vtk {
        version: Version::new((1, 0)),
        byte_order: ByteOrder::LittleEndian,
        title: String::new(),
        file_path: None,
        data,
    };
    let mut bytes = b"<?xml version=\"1.0\"?>\n".to_vec();
    vtk.write_xml(&mut bytes).map_err(|e| VtkError::Encode {
        path: path.to_path_buf(),
        message: e.to_string(),
    })?;
    bytes.push(b'\n');
    Ok(bytes)
}

/// Writes `points` as VTK_VERTEX cells (one per point) in a `.vtu` unstructured grid with one
/// tuple of every field per point. For spheres, add a `"radius"` scalar: in ParaView apply a
/// Glyph filter (Sphere, Scale Array = radius, scale factor 2 for a diameter-sized glyph).
///
/// Zero points give a valid empty file that still declares every field.
pub fn write_points_vtu(
    path: &Path,
    points: &[[f64; 3]],
    point_fields: &[Field],
) -> Result<(), VtkError> {
    let n = points.len();
    check_count(path, "points", n)?;
    let attributes = prepare_fields(path, FieldLocation::Point, point_fields, n)?;
    let bytes = if n == 0 {
        // Written by hand: vtkio 0.6 skips the NumberOfCells attribute when it is 0 (serde
        // `skip_serializing_if = "is_zero"` on its xml::Piece), and VTK's
        // vtkXMLUnstructuredGridReader then fails with "Piece 0 is missing its NumberOfCells
        // attribute", so an empty .vtu from vtkio is unreadable.
        empty_vtu_xml(point_fields)
    } else {
        let piece = UnstructuredGridPiece {
            points: flatten(points),
            cells: Cells {
                cell_verts: VertexNumbers::XML {
                    connectivity: (0..n as u64).collect(),
                    offsets: (1..=n as u64).collect(),
                },
                types: vec![CellType::Vertex; n],
            },
            data: Attributes {
                point: attributes,
                cell: Vec::new(),
            },
        };
        encode(path, DataSet::inline(piece))?
    };
    write_atomic(path, &bytes)?;
    Ok(())
}

/// The `.vtu` of zero points, in the same layout vtkio writes for non-empty grids, with an
/// empty array for every field (names already validated by [`prepare_fields`]).
fn empty_vtu_xml(point_fields: &[Field]) -> Vec<u8> {
    // An empty binary array is its 8-byte UInt64 length header (0), base64-encoded.
    const EMPTY: &str = "AAAAAAAAAAA=";
    let mut active = String::new();
    if let Some(f) = point_fields
        .iter()
        .find(|f| matches!(f, Field::Scalar { .. }))
    {
        active.push_str(&format!(" Scalars=\"{}\"", xml_escape(f.name())));
    }
    if let Some(f) = point_fields
        .iter()
        .find(|f| matches!(f, Field::Vector { .. }))
    {
        active.push_str(&format!(" Vectors=\"{}\"", xml_escape(f.name())));
    }
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n\
         <VTKFile type=\"UnstructuredGrid\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt64\">\n\
         <UnstructuredGrid>\n\
         <Piece NumberOfPoints=\"0\" NumberOfCells=\"0\">\n",
    );
    if point_fields.is_empty() {
        s.push_str("<PointData/>\n");
    } else {
        s.push_str(&format!("<PointData{active}>\n"));
        for f in point_fields {
            s.push_str(&format!(
                "<DataArray type=\"{}\" Name=\"{}\" format=\"binary\" NumberOfComponents=\"{}\">{EMPTY}</DataArray>\n",
                f.vtk_type(),
                xml_escape(f.name()),
                f.num_components()
            ));
        }
        s.push_str("</PointData>\n");
    }
    s.push_str(&format!(
        "<CellData/>\n\
         <Points><DataArray type=\"Float64\" format=\"binary\" NumberOfComponents=\"3\">{EMPTY}</DataArray></Points>\n\
         <Cells>\n\
         <DataArray type=\"UInt64\" Name=\"connectivity\" format=\"binary\" NumberOfComponents=\"1\">{EMPTY}</DataArray>\n\
         <DataArray type=\"UInt64\" Name=\"offsets\" format=\"binary\" NumberOfComponents=\"1\">{EMPTY}</DataArray>\n\
         <DataArray type=\"UInt8\" Name=\"types\" format=\"binary\" NumberOfComponents=\"1\">{EMPTY}</DataArray>\n\
         </Cells>\n\
         </Piece>\n\
         </UnstructuredGrid>\n\
         </VTKFile>\n"
    ));
    s.into_bytes()
}

/// Writes polylines in a `.vtp`: each entry of `lines` lists point indices (2 for a contact
/// line between two centres, n for a fibre). `point_fields` have one tuple per point,
/// `cell_fields` one per line. Zero points and zero lines give a valid empty file.
pub fn write_lines_vtp(
    path: &Path,
    points: &[[f64; 3]],
    lines: &[Vec<u32>],
    point_fields: &[Field],
    cell_fields: &[Field],
) -> Result<(), VtkError> {
    check_count(path, "points", points.len())?;
    let topology = cell_topology(path, "line", 2, lines, points.len())?;
    let point = prepare_fields(path, FieldLocation::Point, point_fields, points.len())?;
    let cell = prepare_fields(path, FieldLocation::Cell, cell_fields, lines.len())?;
    let piece = PolyDataPiece {
        points: flatten(points),
        verts: None,
        lines: Some(topology),
        polys: None,
        strips: None,
        data: Attributes { point, cell },
    };
    let bytes = encode(path, DataSet::inline(piece))?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// Writes polygons in a `.vtp` (wall surfaces: one quad per plane, a quad strip around a
/// cylinder). Each entry of `polys` lists at least 3 point indices in order around the
/// polygon; `cell_fields` have one tuple per polygon.
pub fn write_polys_vtp(
    path: &Path,
    points: &[[f64; 3]],
    polys: &[Vec<u32>],
    cell_fields: &[Field],
) -> Result<(), VtkError> {
    check_count(path, "points", points.len())?;
    let topology = cell_topology(path, "polygon", 3, polys, points.len())?;
    let cell = prepare_fields(path, FieldLocation::Cell, cell_fields, polys.len())?;
    let piece = PolyDataPiece {
        points: flatten(points),
        verts: None,
        lines: None,
        polys: Some(topology),
        strips: None,
        data: Attributes {
            point: Vec::new(),
            cell,
        },
    };
    let bytes = encode(path, DataSet::inline(piece))?;
    write_atomic(path, &bytes)?;
    Ok(())
}

/// One data file of a [`PvdSeries`].
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PvdEntry {
    /// Physical time in seconds.
    pub time: f64,
    /// Block index within one time (e.g. 0 spheres, 1 contacts, 2 walls, 3 clumps).
    pub part: u32,
    /// Block name shown in ParaView's multiblock inspector.
    pub name: String,
    /// Data file, relative to the `.pvd`'s folder.
    pub file: String,
}

/// A ParaView collection (`.pvd`): one `DataSet` entry per (time, part, file), so ParaView
/// shows one multiblock per time step with a named block per part.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct PvdSeries {
    path: PathBuf,
    entries: Vec<PvdEntry>,
}

impl PvdSeries {
    /// A series to be written to `path` (nothing is written until [`PvdSeries::write`]).
    pub fn new(path: &Path) -> Self {
        PvdSeries {
            path: path.to_path_buf(),
            entries: Vec::new(),
        }
    }

    /// The `.pvd` path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The folder that entry file names are relative to.
    pub fn dir(&self) -> &Path {
        self.path.parent().unwrap_or_else(|| Path::new(""))
    }

    /// The entries added so far, in order of addition.
    pub fn entries(&self) -> &[PvdEntry] {
        &self.entries
    }

    /// Adds `file` (relative to the `.pvd`'s folder) as block `part` named `name` at physical
    /// time `time` (s). Adding the same (time, part) again replaces that entry, so rewriting a
    /// snapshot after a restart does not duplicate it. Bad values (NaN time, empty file) are
    /// reported by [`PvdSeries::write`].
    pub fn add(&mut self, time: f64, part: u32, name: &str, file: &str) {
        let entry = PvdEntry {
            time,
            part,
            name: name.to_string(),
            file: file.to_string(),
        };
        match self
            .entries
            .iter_mut()
            .find(|e| e.time.to_bits() == time.to_bits() && e.part == part)
        {
            Some(existing) => *existing = entry,
            None => self.entries.push(entry),
        }
    }

    /// The `.pvd` XML text; times are written in Rust's shortest round-trip exponent form
    /// (`1.25e-3`), so they read back bit-exact.
    pub fn to_xml(&self) -> Result<String, VtkError> {
        for e in &self.entries {
            if !e.time.is_finite() {
                return Err(VtkError::invalid(
                    &self.path,
                    InvalidData::NonFiniteTime {
                        file: e.file.clone(),
                        time: e.time,
                    },
                ));
            }
            if e.file.is_empty() {
                return Err(VtkError::invalid(
                    &self.path,
                    InvalidData::EmptyFileName { time: e.time },
                ));
            }
        }
        let mut sorted: Vec<&PvdEntry> = self.entries.iter().collect();
        // Stable: within one time, parts keep their order of addition.
        sorted.sort_by(|a, b| a.time.total_cmp(&b.time));
        let mut s = String::from(
            "<?xml version=\"1.0\"?>\n\
             <VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n\
             \x20 <Collection>\n",
        );
        for e in sorted {
            s.push_str(&format!(
                "    <DataSet timestep=\"{:e}\" group=\"\" part=\"{}\" name=\"{}\" file=\"{}\"/>\n",
                e.time,
                e.part,
                xml_escape(&e.name),
                xml_escape(&e.file)
            ));
        }
        s.push_str("  </Collection>\n</VTKFile>\n");
        Ok(s)
    }

    /// Writes (atomically replaces) the `.pvd` with every entry so far. Call it after each
    /// output step so an interrupted run still has a valid collection.
    pub fn write(&self) -> Result<(), VtkError> {
        let xml = self.to_xml()?;
        write_atomic(&self.path, xml.as_bytes())?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn test_dir(tag: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("sandrubber-vtk-unit-{}-{tag}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    #[test]
    fn field_length_mismatch_names_the_field() {
        let dir = test_dir("len");
        let p = dir.join("s.vtu");
        let err = write_points_vtu(
            &p,
            &[[0.0; 3], [1.0, 0.0, 0.0]],
            &[Field::scalar("radius", vec![1.0])],
        )
        .unwrap_err();
        let msg = err.to_string();
        assert!(msg.contains("'radius'"), "{msg}");
        assert!(msg.contains("has 1 values but there are 2 points"), "{msg}");
        let err = write_lines_vtp(
            &dir.join("c.vtp"),
            &[[0.0; 3], [1.0, 0.0, 0.0]],
            &[vec![0, 1]],
            &[],
            &[Field::vector("force", vec![])],
        )
        .unwrap_err();
        assert!(
            matches!(
                &err,
                VtkError::Invalid { problem: InvalidData::FieldLength { name, location: FieldLocation::Cell, expected: 1, got: 0 }, .. } if name == "force"
            ),
            "{err}"
        );
        assert!(!p.exists());
        assert!(std::fs::read_dir(&dir).unwrap().next().is_none());
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn bad_topology_is_an_error_not_a_panic() {
        let dir = test_dir("topo");
        let pts = [[0.0; 3], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]];
        let err = write_lines_vtp(&dir.join("l.vtp"), &pts, &[vec![0, 3]], &[], &[]).unwrap_err();
        assert!(
            err.to_string().contains("line 0 refers to point 3"),
            "{err}"
        );
        let err = write_lines_vtp(&dir.join("l.vtp"), &pts, &[vec![0]], &[], &[]).unwrap_err();
        assert!(err.to_string().contains("line 0 has 1 point(s)"), "{err}");
        let err = write_polys_vtp(&dir.join("w.vtp"), &pts, &[vec![0, 1, 2], vec![0, 1]], &[])
            .unwrap_err();
        assert!(
            err.to_string().contains("polygon 1 has 2 point(s)"),
            "{err}"
        );
        let fields = [
            Field::scalar("a", vec![0.0; 3]),
            Field::int("a", vec![0; 3]),
        ];
        let err = write_points_vtu(&dir.join("p.vtu"), &pts, &fields).unwrap_err();
        assert!(err.to_string().contains("'a' is given twice"), "{err}");
        let err = write_points_vtu(&dir.join("p.vtu"), &pts, &[Field::scalar("", vec![0.0; 3])])
            .unwrap_err();
        assert!(err.to_string().contains("empty"), "{err}");
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn names_are_xml_escaped() {
        let dir = test_dir("esc");
        let p = dir.join("p.vtu");
        let fields = [Field::scalar("<F_n> & \"s\"", vec![1.0])];
        write_points_vtu(&p, &[[0.0; 3]], &fields).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.contains("Name=\"&lt;F_n&gt; &amp; &quot;s&quot;\""),
            "{text}"
        );
        write_points_vtu(&p, &[], &[Field::scalar("<F_n> & \"s\"", vec![])]).unwrap();
        let text = std::fs::read_to_string(&p).unwrap();
        assert!(
            text.contains("Name=\"&lt;F_n&gt; &amp; &quot;s&quot;\""),
            "{text}"
        );
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn pvd_times_round_trip_and_entries_replace() {
        let mut pvd = PvdSeries::new(Path::new("runs/x/series.pvd"));
        pvd.add(0.1 + 0.2, 0, "spheres", "s_1.vtu");
        pvd.add(0.0, 0, "spheres", "s_0.vtu");
        pvd.add(0.0, 1, "contacts", "c_0.vtp");
        pvd.add(0.0, 1, "contacts", "c_0b.vtp");
        let xml = pvd.to_xml().unwrap();
        assert_eq!(pvd.entries().len(), 3);
        assert!(xml.contains("timestep=\"3.0000000000000004e-1\""), "{xml}");
        assert!(xml.contains("file=\"c_0b.vtp\""), "{xml}");
        assert!(!xml.contains("c_0.vtp"), "{xml}");
        let t: f64 = "3.0000000000000004e-1".parse().unwrap();
        assert_eq!(t, 0.1 + 0.2);
        // Sorted by time, parts in order of addition.
        let s0 = xml.find("s_0.vtu").unwrap();
        let c0 = xml.find("c_0b.vtp").unwrap();
        let s1 = xml.find("s_1.vtu").unwrap();
        assert!(s0 < c0 && c0 < s1, "{xml}");
        pvd.add(f64::NAN, 0, "spheres", "bad.vtu");
        let err = pvd.to_xml().unwrap_err();
        assert!(err.to_string().contains("'bad.vtu' is not finite"), "{err}");
    }
}
