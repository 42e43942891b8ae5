//! Grain shapes for the shear specimen: bubble-packed clumps from the shape library.

use super::config::ShearConfig;
use super::specimen::GrainShape;
use crate::engine::Vec3;
use rand::{Rng, SeedableRng};
use std::path::Path;

/// Provisional irregular clumps (spheres inside a random ellipsoid), unit equivalent diameter.
pub fn grain_shapes(cfg: &ShearConfig, _base: &Path) -> Result<Vec<GrainShape>, String> {
    let n = cfg.shapes.procedural.max(1);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(cfg.shapes.seed);
    let mut out = Vec::new();
    for k in 0..n {
        let ax = Vec3::new(
            rng.gen_range(0.55..0.7),
            rng.gen_range(0.45..0.55),
            rng.gen_range(0.35..0.45),
        );
        let mut sph = Vec::new();
        for _ in 0..10 {
            let p = Vec3::new(
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
                rng.gen_range(-1.0..1.0),
            )
            .normalize()
                * rng.gen_range(0.0..0.6);
            let c = p.component_mul(&ax);
            sph.push((c, ax.min() * rng.gen_range(0.55..1.0)));
        }
        let g = GrainShape::new(format!("p{k}"), sph);
        let s = (std::f64::consts::PI / 6.0 / g.unit.volume).cbrt();
        let sph: Vec<(Vec3, f64)> = g.spheres.iter().map(|(c, r)| (c * s, r * s)).collect();
        out.push(GrainShape::new(format!("p{k}"), sph));
    }
    Ok(out)
}
