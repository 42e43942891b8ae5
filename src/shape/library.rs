//! Clump templates for a set of grain shapes, bubble-packed in parallel and cached on disk.
//!
//! A [`Template`] is **dimensionless**: the mesh is moved so its centroid is the origin and
//! scaled so its equivalent-volume diameter is 1; spheres, volumes and statistics are in that
//! frame. The user of a library scales each grain by its sampled diameter `D` (sphere centres and
//! radii times `D`, volumes times `D³`), so one template serves all sizes. The source mesh's own
//! size is kept in [`Template::source_diameter`] (m). Orientation is the source mesh's; rotate
//! at will.
//!
//! **Cache.** Each template is stored as JSON in `cache_dir/template-<key>.json`, `key` the
//! SHA-256 of: [`ALGORITHM_VERSION`], the template's name, the shape's source (the STL file's
//! bytes and `scale`; or the procedural generator's version, parameters, seed and index), and the
//! bit patterns of `ratio` and `distance`. A file that does not parse or holds another key is
//! ignored and rewritten; files are written atomically. The conventional directory is
//! [`DEFAULT_CACHE_DIR`] in the working directory.
//!
//! **Parallel and deterministic.** Meshes are made (procedural: drawn in order from one
//! `Pcg64` seeded with `seed`) or read first, then packed with rayon, one template per task, each
//! task sequential; results are collected in input order, and the first failing shape in that
//! order is the error reported. The output does not depend on the number of threads.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use rand::SeedableRng;
use rand_pcg::Pcg64;
use rayon::prelude::*;

use super::bubble::{bubble_pack, union_distance, BubbleParams};
use super::error::ShapeError;
use super::mesh::Mesh;
use super::procedural::{self, GrainParams, GENERATOR_VERSION};
use super::stats::{shape_stats, volume_moments, ShapeStats};
use super::stl::parse_stl;
use crate::engine::clump::{mass_properties, InertiaRule};
use crate::harness::sha256::hex_digest;
use crate::io::atomic::write_atomic;

/// Bumped whenever a template for the same input would come out differently (cache key).
pub const ALGORITHM_VERSION: u32 = 1;

/// The conventional cache directory, relative to the working directory.
pub const DEFAULT_CACHE_DIR: &str = ".sandrubber-cache";

/// One grain shape as a clump of spheres, dimensionless (equivalent diameter 1, centroid at the
/// origin; see the module docs).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Template {
    /// STL file stem, or `grain_NNN` for procedural grains.
    pub name: String,
    /// Sphere centres and radii.
    pub spheres: Vec<(Vector3<f64>, f64)>,
    /// Volume of the mesh (π/6 up to round-off).
    pub mesh_volume: f64,
    /// Volume of the union of the spheres (each overlap once).
    pub clump_volume: f64,
    /// `(clump_volume − mesh_volume) / mesh_volume` (negative: the clump is inside the mesh).
    pub volume_error: f64,
    /// Mean over mesh vertices of the distance from the vertex to the clump's surface, over the
    /// equivalent radius 1/2.
    pub surface_error_mean: f64,
    /// Largest such distance, over the equivalent radius.
    pub surface_error_max: f64,
    /// Statistics of the mesh, in the dimensionless frame.
    pub stats: ShapeStats,
    /// Bubble-packing `ratio` used.
    pub ratio: f64,
    /// Bubble-packing `distance` used, degrees.
    pub distance: f64,
    /// Equivalent-volume diameter of the source mesh, m.
    pub source_diameter: f64,
}

/// Where the shapes come from.
#[derive(Debug, Clone, PartialEq)]
pub enum ShapeSource {
    /// `count` procedural grains ([`procedural::grain`] with default [`GrainParams`]) drawn from
    /// one `Pcg64` seeded with `seed`.
    Procedural {
        /// Number of grains.
        count: usize,
        /// Seed.
        seed: u64,
    },
    /// STL files, coordinates times `scale` metres per file unit.
    Stl {
        /// The files.
        files: Vec<PathBuf>,
        /// Metres per file unit (1e-3 for mm).
        scale: f64,
    },
}

/// A shape to pack: its name, mesh (m) and the text its cache key is made from.
#[derive(Debug, Clone)]
pub struct NamedMesh {
    /// Template name.
    pub name: String,
    /// Where it came from, for error messages.
    pub origin: String,
    /// The mesh, m, validated.
    pub mesh: Mesh,
    /// Text identifying the shape's source (hashed into the cache key).
    pub identity: String,
}

/// The meshes of `source`, read or generated and validated, in order.
pub fn meshes(source: &ShapeSource) -> Result<Vec<NamedMesh>, ShapeError> {
    match source {
        ShapeSource::Procedural { count, seed } => {
            let params = GrainParams::default();
            let params_json = serde_json::to_string(&params).unwrap_or_default();
            let mut rng = Pcg64::seed_from_u64(*seed);
            (0..*count)
                .map(|k| {
                    let name = format!("grain_{k:03}");
                    let origin = format!("procedural {name} (seed {seed})");
                    let mesh = procedural::grain(&mut rng, &params);
                    mesh.validate(&origin)?;
                    Ok(NamedMesh {
                        identity: format!(
                            "procedural generator {GENERATOR_VERSION} params {params_json} \
                             seed {seed} index {k}"
                        ),
                        name,
                        origin,
                        mesh,
                    })
                })
                .collect()
        }
        ShapeSource::Stl { files, scale } => {
            if !(scale.is_finite() && *scale > 0.0) {
                return Err(ShapeError::parameter(
                    "scale",
                    scale,
                    "a finite number > 0 of metres per STL file unit (1e-3 for files in mm)",
                ));
            }
            files
                .iter()
                .map(|path| {
                    let bytes = std::fs::read(path).map_err(|source| ShapeError::Read {
                        path: path.clone(),
                        source,
                    })?;
                    let origin = format!("'{}'", path.display());
                    let mesh = parse_stl(&bytes, &origin)?.map(|v| v * *scale);
                    let name = path
                        .file_stem()
                        .map(|s| s.to_string_lossy().into_owned())
                        .unwrap_or_else(|| "stl".into());
                    Ok(NamedMesh {
                        identity: format!(
                            "stl sha256 {} scale {:016x}",
                            hex_digest(&bytes),
                            scale.to_bits()
                        ),
                        name,
                        origin,
                        mesh,
                    })
                })
                .collect()
        }
    }
}

/// The templates of `source` for bubble-packing parameters `ratio` and `distance` (degrees),
/// from the cache under `cache_dir` where present (created if missing), else packed (in
/// parallel on the current rayon pool) and stored there. `None`: no cache.
pub fn library(
    source: &ShapeSource,
    ratio: f64,
    distance: f64,
    cache_dir: Option<&Path>,
) -> Result<Vec<Template>, ShapeError> {
    let params = BubbleParams::new(ratio, distance)?;
    if let ShapeSource::Procedural { count: 0, .. } = source {
        return Err(ShapeError::parameter(
            "count",
            0,
            "at least one procedural grain",
        ));
    }
    if let ShapeSource::Stl { files, .. } = source {
        if files.is_empty() {
            return Err(ShapeError::parameter(
                "files",
                "(none)",
                "at least one STL file",
            ));
        }
    }
    let shapes = meshes(source)?;
    if let Some(dir) = cache_dir {
        std::fs::create_dir_all(dir).map_err(|source| {
            ShapeError::Write(crate::io::atomic::IoError::Create {
                path: dir.to_path_buf(),
                source,
            })
        })?;
    }
    let results: Vec<Result<Template, ShapeError>> = shapes
        .par_iter()
        .map(|s| {
            let key = cache_key(s, params);
            let path = cache_dir.map(|d| d.join(format!("template-{key}.json")));
            if let Some(t) = path.as_deref().and_then(|p| read_cached(p, &key)) {
                return Ok(t);
            }
            let t = template_from_mesh(&s.name, &s.mesh, params, &s.origin)?;
            if let Some(p) = &path {
                let entry = CacheEntry {
                    key: key.clone(),
                    template: t.clone(),
                };
                // Serialising plain numbers and strings cannot fail.
                let json = serde_json::to_vec_pretty(&entry).unwrap_or_default();
                write_atomic(p, &json)?;
            }
            Ok(t)
        })
        .collect();
    results.into_iter().collect()
}

/// Packs one validated mesh (m) into its dimensionless template.
pub fn template_from_mesh(
    name: &str,
    mesh: &Mesh,
    params: BubbleParams,
    origin: &str,
) -> Result<Template, ShapeError> {
    let (volume, centroid, _) = volume_moments(mesh);
    let d_eq = (6.0 * volume / std::f64::consts::PI).cbrt();
    let unit = mesh.map(|v| (v - centroid) / d_eq);
    let stats = shape_stats(&unit, origin)?;
    let packing = bubble_pack(&unit, params, origin)?;
    let clump_volume = mass_properties(&packing.spheres, 1.0, InertiaRule::default()).volume;
    let mesh_volume = stats.volume;
    let r_eq = 0.5;
    let dist: Vec<f64> = unit
        .vertices
        .iter()
        .map(|v| union_distance(v, &packing.spheres).abs() / r_eq)
        .collect();
    Ok(Template {
        name: name.to_string(),
        spheres: packing.spheres,
        mesh_volume,
        clump_volume,
        volume_error: (clump_volume - mesh_volume) / mesh_volume,
        surface_error_mean: dist.iter().sum::<f64>() / dist.len() as f64,
        surface_error_max: dist.iter().copied().fold(0.0, f64::max),
        stats,
        ratio: params.ratio,
        distance: params.distance,
        source_diameter: d_eq,
    })
}

/// A template as stored in the cache, with the key it was stored under.
#[derive(serde::Serialize, serde::Deserialize)]
struct CacheEntry {
    key: String,
    template: Template,
}

fn cache_key(s: &NamedMesh, p: BubbleParams) -> String {
    hex_digest(
        format!(
            "sandrubber shape template\nalgorithm {ALGORITHM_VERSION}\nname {}\nsource {}\n\
             ratio {:016x}\ndistance {:016x}\n",
            s.name,
            s.identity,
            p.ratio.to_bits(),
            p.distance.to_bits()
        )
        .as_bytes(),
    )
}

/// The cached template at `path` if it exists, parses, carries `key` and is usable; else `None`
/// (the caller rebuilds and overwrites it).
fn read_cached(path: &Path, key: &str) -> Option<Template> {
    let bytes = std::fs::read(path).ok()?;
    let entry: CacheEntry = serde_json::from_slice(&bytes).ok()?;
    let t = entry.template;
    let usable = entry.key == key
        && !t.spheres.is_empty()
        && t.spheres
            .iter()
            .all(|(c, r)| c.iter().all(|x| x.is_finite()) && r.is_finite() && *r > 0.0);
    usable.then_some(t)
}
