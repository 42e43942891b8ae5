//! Grain shapes for the shear specimen: bubble-packed clumps from the shape library
//! ([`crate::shape`]), cached under `.sandrubber-cache/` in the working directory.

use super::config::ShearConfig;
use super::specimen::GrainShape;
use crate::shape::{self, ShapeSource};
use std::path::Path;

/// The templates of the run's `[shapes]` (procedural, or STL files relative to `base`), at unit
/// equivalent-volume diameter, as grain shapes.
pub fn grain_shapes(cfg: &ShearConfig, base: &Path) -> Result<Vec<GrainShape>, String> {
    let sh = &cfg.shapes;
    let source = if sh.stl.is_empty() {
        ShapeSource::Procedural {
            count: sh.procedural,
            seed: sh.seed,
        }
    } else {
        ShapeSource::Stl {
            files: sh.stl.iter().map(|f| base.join(f)).collect(),
            scale: sh.stl_scale,
        }
    };
    let cache = Path::new(shape::library::DEFAULT_CACHE_DIR);
    let templates = shape::library::library(&source, sh.ratio, sh.distance, Some(cache))
        .map_err(|e| format!("shapes: {e}"))?;
    Ok(templates
        .into_iter()
        .map(|t| GrainShape::new(t.name, t.spheres))
        .collect())
}
