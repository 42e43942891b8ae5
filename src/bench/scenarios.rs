//! The bench scenarios, built in memory:
//!
//! - **A** — the engine-core packing: spheres of radius 0.5 mm, 2650 kg/m³, kn = 1e4 N/m,
//!   ks = kn/1.5, μ = 0.5, dt = 1e-6 s, gravity, damping 0.7, a box of plane walls, settled;
//!   Verlet search distance (skin) 0.5 mm. The settled state is cached (see [`packing`]).
//! - **B** — 1,000 clumps of 25 overlapping spheres (radii 0.25–0.4 mm, one seeded template at
//!   random orientations) on a lattice in a box, settling under gravity from rest: the timed steps
//!   come after 15,000 steps of fall (45 ms), the lower layers landed and the upper ones landing.
//!   Law: YADE's stiffness rule (`kn = 2E*r1r2/(r1+r2)`, E* = 30 MPa: kn ≈ 1e4 N/m as in A) so
//!   YADE can take the same state.
//! - **C** — 1,000 rubber fibres (7 bonded spheres of radius 0.5 mm spaced 0.5 mm: 1 × 1 × 4 mm)
//!   on a lattice in a box, settling under gravity, timed after the same fall: bonds (only the
//!   bond between neighbours: linear part "none") plus contacts (kn = 1e3 N/m).
//! - **D** — the mini direct shear (`scenarios/shear_mini.toml`): prepared and consolidated as
//!   `sandrubber shear` does, then the shear step itself (lower half moving, servo on the plate).
//! - **P** — the same for the paper specimen at a tenth of its volume ([`PAPER_TENTH`]): the
//!   paper's grains and density of contacts at 56,246 spheres, the figure the paper-scale
//!   estimate rests on. Not in the default list (preparing it takes ~6 min on 2 cores, once).
//!
//! The consolidated specimens of D and P are cached as checkpoints next to A's packing.

use crate::engine::clump::{self, InertiaRule, MassProperties};
use crate::engine::state::{BodySpec, State};
use crate::engine::wall::{Wall, WallMotion, WallShape};
use crate::engine::world::{MaterialTable, Params, World};
use crate::engine::{Quat, Vec3};
use crate::physics::contact::{Normal, PairLaw, StiffnessRule, Tangential};
use rand::{Rng, SeedableRng};
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Instant;

/// Radius of the spheres of scenario A.
pub const R: f64 = 0.5e-3;
/// Verlet skin of scenarios A–C, m: candidate pairs within `r1 + r2 + SKIN`.
pub const SKIN: f64 = 0.5e-3;

/// One scenario ready to time.
pub struct Scenario {
    pub key: char,
    pub title: String,
    pub world: World,
    /// The top plate of the shear box, servo-controlled between the two halves of each step.
    pub servo: Option<(usize, f64)>,
    /// The shear scenarios' critical step by the a-priori bound (`Specimen::dt_critical`).
    pub dt_bound: Option<f64>,
}

impl Scenario {
    /// One step as the scenario's own driver does it.
    pub fn step(&self, w: &mut World, servo: &mut Option<crate::scenario::shear::servo::Servo>) {
        match (self.servo, servo.as_mut()) {
            (Some((top, _)), Some(s)) => {
                w.compute_forces();
                s.apply(w, top);
                w.integrate();
            }
            _ => w.step(),
        }
    }
    /// A fresh servo for a timed run (the servo keeps an integral).
    pub fn new_servo(&self) -> Option<crate::scenario::shear::servo::Servo> {
        self.servo
            .map(|(_, target)| crate::scenario::shear::servo::Servo::new(target, 1.0))
    }
}

fn law(normal: Normal) -> PairLaw {
    PairLaw {
        normal,
        tangential: Tangential::Coulomb {
            kappa: 1.5,
            mu: 0.5,
        },
        rolling: None,
        damping: None,
        cohesion: None,
    }
}

fn one_material(name: &str, density: f64, l: PairLaw) -> MaterialTable {
    MaterialTable {
        names: vec![name.into()],
        density: vec![density],
        laws: vec![Some(l)],
    }
}

/// Five or six planes bounding `lo`–`hi` (all of material 0); the top only if `top`.
fn box_walls(lo: Vec3, hi: Vec3, top: bool) -> Vec<Wall> {
    let plane = |name: &str, point: Vec3, normal: Vec3| {
        Wall::new(
            name,
            WallShape::Plane { point, normal },
            WallMotion::Fixed,
            0,
        )
    };
    let mut w = vec![
        plane("bottom", lo, Vec3::z()),
        plane("x0", lo, Vec3::x()),
        plane("x1", hi, -Vec3::x()),
        plane("y0", lo, Vec3::y()),
        plane("y1", hi, -Vec3::y()),
    ];
    if top {
        w.push(plane("top", hi, -Vec3::z()));
    }
    w
}

fn params(dt: f64) -> Params {
    Params {
        dt,
        gravity: Vec3::new(0.0, 0.0, -9.81),
        damping: 0.7,
        skin: SKIN,
        rotation: Default::default(),
    }
}

/// The loose lattice of scenario A before settling.
fn packing_world(n: usize) -> World {
    let materials = one_material("grain", 2650.0, law(Normal::LinearFixed { kn: 1e4 }));
    let side = (n as f64 / 20.0).sqrt().ceil() as usize; // about 20 layers
    let spacing = 2.0 * R * 1.02;
    let width = side as f64 * spacing;
    let mut rng = rand_pcg::Pcg64::seed_from_u64(2024);
    let mut state = State::default();
    for k in 0..n {
        let (ix, iy, iz) = (k % side, (k / side) % side, k / (side * side));
        let jitter =
            Vec3::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0), 0.0) * (0.005 * R);
        let c = Vec3::new(
            (ix as f64 + 0.5) * spacing,
            (iy as f64 + 0.5) * spacing,
            (iz as f64 + 0.5) * spacing,
        ) + jitter;
        add_sphere(&mut state, c, R, Vec3::zeros(), Vec3::zeros());
    }
    let h = 40.0 * spacing;
    let walls = box_walls(Vec3::zeros(), Vec3::new(width, width, h), true);
    World::new(state, walls, materials, params(1e-6))
}

fn add_sphere(state: &mut State, c: Vec3, r: f64, v: Vec3, w: Vec3) {
    let spec = BodySpec {
        spheres: vec![(c, r)],
        material: 0,
        velocity: v,
        omega: w,
        blocked: 0,
    };
    let p = clump::mass_properties(&spec.spheres, 2650.0, InertiaRule::default());
    state.add_body(&spec, &p);
}

/// The cached settled packing: body positions, velocities and angular velocities.
#[derive(Serialize, Deserialize)]
struct PackingCache {
    format: String,
    spheres: usize,
    settle_steps: u64,
    pos: Vec<[f64; 3]>,
    vel: Vec<[f64; 3]>,
    omega: Vec<[f64; 3]>,
}

const PACKING_FORMAT: &str = "sandrubber-bench-packing/1";

/// Scenario A: the settled packing of `n` spheres. Settling (dt = 3e-6 s, a quarter of the
/// critical √(m/k) = 1.18e-5 s, damping 0.7) runs until the kinetic energy is below
/// 1e-9·(weight·R), at least 6,000 and at most 40,000 steps; the result (positions and
/// velocities, exact through JSON's shortest round-trip floats) is cached in
/// `cache/packing_<n>.json` so later runs start at once. The state rebuilt from the cache has no
/// contact history; 200 steps at dt = 1e-6 s before timing restore the shear springs.
pub fn packing(n: usize, cache: Option<&Path>, log: &mut dyn FnMut(String)) -> World {
    let file = cache.map(|d| d.join(format!("packing_{n}.json")));
    if let Some(f) = &file {
        if let Some(c) = std::fs::read(f)
            .ok()
            .and_then(|b| serde_json::from_slice::<PackingCache>(&b).ok())
            .filter(|c| c.format == PACKING_FORMAT && c.spheres == n && c.pos.len() == n)
        {
            let base = packing_world(n);
            let mut state = State::default();
            for k in 0..n {
                add_sphere(
                    &mut state,
                    c.pos[k].into(),
                    R,
                    c.vel[k].into(),
                    c.omega[k].into(),
                );
            }
            let mut w = World::new(state, base.walls, base.materials, base.params);
            for _ in 0..200 {
                w.step();
            }
            log(format!(
                "scenario A: settled packing of {n} spheres read from {} (settled in {} steps)",
                f.display(),
                c.settle_steps
            ));
            return w;
        }
    }
    let mut w = packing_world(n);
    w.params.dt = 3e-6;
    let t0 = Instant::now();
    let weight: f64 = w.state.bodies.mass.iter().sum::<f64>() * 9.81;
    let mut k = 0u64;
    loop {
        w.step();
        k += 1;
        if k.is_multiple_of(2000) {
            let ke = w.kinetic_energy();
            if (k >= 6000 && ke < 1e-9 * weight * R) || k >= 40_000 {
                break;
            }
        }
    }
    log(format!(
        "scenario A: settled {n} spheres in {k} steps ({:.1} s); the bottom wall carries {:.3} of the weight (the side walls the rest, by friction)",
        t0.elapsed().as_secs_f64(),
        w.walls[0].force.z.abs() / weight
    ));
    w.params.dt = 1e-6;
    if let Some(f) = &file {
        let b = &w.state.bodies;
        let a = |v: &Vec<Vec3>| v.iter().map(|x| [x.x, x.y, x.z]).collect::<Vec<_>>();
        let c = PackingCache {
            format: PACKING_FORMAT.into(),
            spheres: n,
            settle_steps: k,
            pos: a(&b.pos),
            vel: a(&b.vel),
            omega: a(&b.omega),
        };
        let ok = std::fs::create_dir_all(f.parent().unwrap_or(Path::new("."))).is_ok()
            && crate::io::atomic::write_atomic(
                f,
                serde_json::to_string(&c).unwrap_or_default().as_bytes(),
            )
            .is_ok();
        if !ok {
            log(format!("note: could not write the cache {}", f.display()));
        }
        // Rebuild from the cached numbers so a first run and a cached run time the same state.
        return packing(n, cache, log);
    }
    w
}

/// A seeded template of 25 overlapping spheres (centres in an ellipsoid of semi-axes
/// 0.6 × 0.45 × 0.35 mm, radii 0.25–0.4 mm), in its own frame.
fn clump_template(rng: &mut rand_pcg::Pcg64) -> Vec<(Vec3, f64)> {
    let mut t = Vec::new();
    while t.len() < 25 {
        let u = Vec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        );
        if u.norm_squared() > 1.0 {
            continue;
        }
        let c = Vec3::new(0.6e-3 * u.x, 0.45e-3 * u.y, 0.35e-3 * u.z);
        t.push((c, rng.gen_range(0.25e-3..0.4e-3)));
    }
    t
}

fn random_rotation(rng: &mut rand_pcg::Pcg64) -> Quat {
    // Uniform on SO(3) (Shoemake's method).
    let (u1, u2, u3): (f64, f64, f64) = (rng.gen(), rng.gen(), rng.gen());
    let tau = std::f64::consts::TAU;
    let q = nalgebra::Quaternion::new(
        (1.0 - u1).sqrt() * (tau * u2).sin(),
        (1.0 - u1).sqrt() * (tau * u2).cos(),
        u1.sqrt() * (tau * u3).sin(),
        u1.sqrt() * (tau * u3).cos(),
    );
    Quat::from_quaternion(q)
}

/// Scenario B: `count` clumps of 25 spheres.
pub fn clumps(count: usize) -> World {
    let l = law(Normal::Linear {
        e_star: 3e7,
        rule: StiffnessRule::Yade,
    });
    let materials = one_material("sand", 2650.0, l);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(25);
    let template = clump_template(&mut rng);
    let props0 = clump::mass_properties(&template, 2650.0, InertiaRule::default());
    let side = (count as f64).cbrt().ceil() as usize;
    let spacing = 2.2e-3; // > the template's diameter (≤ 2·(0.6 + 0.4) mm)
    let mut state = State::default();
    for k in 0..count {
        let (ix, iy, iz) = (k % side, (k / side) % side, k / (side * side));
        let at = Vec3::new(
            (ix as f64 + 0.5) * spacing,
            (iy as f64 + 0.5) * spacing,
            (iz as f64 + 0.5) * spacing,
        );
        let q = random_rotation(&mut rng);
        let spheres: Vec<(Vec3, f64)> = template
            .iter()
            .map(|&(c, r)| (at + q.transform_vector(&c), r))
            .collect();
        let props = MassProperties {
            centre: at + q.transform_vector(&props0.centre),
            inertia: q.to_rotation_matrix().matrix()
                * props0.inertia
                * q.to_rotation_matrix().matrix().transpose(),
            principal_frame: q * props0.principal_frame,
            ..props0.clone()
        };
        let spec = BodySpec {
            spheres,
            material: 0,
            velocity: Vec3::zeros(),
            omega: Vec3::zeros(),
            blocked: 0,
        };
        state.add_body(&spec, &props);
    }
    let width = side as f64 * spacing;
    let walls = box_walls(Vec3::zeros(), Vec3::new(width, width, 2.0 * width), false);
    let mut w = World::new(state, walls, materials, params(1e-6));
    fall(&mut w, FALL_STEPS);
    w
}

/// Steps of the fall before timing in B and C (at dt = 3e-6 s, 45 ms: the lower layers have
/// landed and the upper ones are falling onto them).
const FALL_STEPS: u64 = 15_000;

/// Lets a scenario fall for `steps` steps at dt = 3e-6 s (well below the critical step of B and
/// C, ≥ 9e-6 s), then sets dt back to 1e-6 s.
fn fall(w: &mut World, steps: u64) {
    w.params.dt = 3e-6;
    for _ in 0..steps {
        w.step();
    }
    w.params.dt = 1e-6;
}

/// Scenario C: `count` fibres of 7 bonded spheres.
pub fn fibres(count: usize) -> World {
    let materials = one_material("rubber", 1100.0, law(Normal::LinearFixed { kn: 1e3 }));
    let r = 0.5e-3;
    let side = (count as f64).cbrt().ceil() as usize;
    let (sx, syz) = (4.6e-3, 1.3e-3);
    let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
    let mut state = State::default();
    let mut firsts = Vec::new();
    for k in 0..count {
        let (ix, iy, iz) = (k % side, (k / side) % side, k / (side * side));
        // Alternate layers along x and y so the fibres cross as they pile up.
        let along_x = iz.is_multiple_of(2);
        let jitter = rng.gen_range(-0.1e-3..0.1e-3);
        let origin = if along_x {
            Vec3::new(
                ix as f64 * sx + r,
                (iy as f64 + 0.5) * syz + jitter,
                (iz as f64 + 0.5) * syz,
            )
        } else {
            Vec3::new(
                (iy as f64 + 0.5) * syz + jitter,
                ix as f64 * sx + r,
                (iz as f64 + 0.5) * syz,
            )
        };
        let dir = if along_x { Vec3::x() } else { Vec3::y() };
        firsts.push(state.spheres.len() as u32);
        for s in 0..7 {
            let spec = BodySpec {
                spheres: vec![(origin + dir * (0.5e-3 * s as f64), r)],
                material: 0,
                velocity: Vec3::zeros(),
                omega: Vec3::zeros(),
                blocked: 0,
            };
            let p = clump::mass_properties(&spec.spheres, 1100.0, InertiaRule::default());
            state.add_body(&spec, &p);
        }
    }
    let width = (side as f64 * sx).max(side as f64 * syz) + 2.0 * r;
    let walls = box_walls(
        Vec3::new(-r, -r, 0.0),
        Vec3::new(width, width, 2.0 * width),
        false,
    );
    let mut w = World::new(state, walls, materials, params(1e-6));
    // Only the bond acts between neighbours (so YADE's cohesive law can take the same fibres).
    w.bonds.params.linear_part = crate::physics::bond::parallel_bond::LinearPart::None;
    for f in firsts {
        w.add_fibre(f, 7);
    }
    fall(&mut w, FALL_STEPS);
    w
}

/// The run file of scenario D: the mini preset as shipped.
pub const MINI_SHEAR: &str = "preset = \"mini\"\n";

/// The run file of scenario P: the paper preset at a tenth of the paper specimen's volume with
/// its aspect ratio (70 × 20 mm → 32.5 × 9.3 mm: D/H = 3.5 kept, 56,246 spheres of the 570,264),
/// the same grains (200 procedural shapes at ratio 0.55 and distance 140, ~25 spheres each),
/// fibres, porosity and laws, and `run.mass_scaling = 100`, the setting the paper-scale target is
/// quoted at (the cost of a sphere-step does not depend on the scaling; the preparation takes
/// √100 = 10 times fewer steps).
pub const PAPER_TENTH: &str = "preset = \"paper\"\nname = \"paper-tenth\"\n[box]\ndiameter = \"32.5 mm\"\nheight = \"9.3 mm\"\n[run]\nmass_scaling = 100\n";

/// Kind of the checkpoint files that cache the prepared specimens of scenarios D and P.
const SPECIMEN_CACHE: &str = "bench-specimen";

/// The direct shear of the run file `text` as `sandrubber shear` prepares and consolidates it,
/// at the start of shearing: the lower half moving at the shear speed, the servo on the plate.
/// The consolidated specimen is cached as a checkpoint (`cache/specimen_<key>.ckpt`) and read
/// back bit for bit when it was written by this program version for the same configuration;
/// anything else (another version, another configuration, a damaged file) prepares it again.
/// Scenarios D ([`MINI_SHEAR`]) and P ([`PAPER_TENTH`]).
pub fn shear_step(
    key: char,
    text: &str,
    what: &str,
    base: &Path,
    cache: Option<&Path>,
    log: &mut dyn FnMut(String),
) -> anyhow::Result<Scenario> {
    use crate::scenario::shear::{self, config as sc};
    let cfg = sc::from_str(text, &format!("(scenario {key})"))?;
    let file = cache.map(|d| d.join(format!("specimen_{key}.ckpt")));
    let cached = file.as_ref().and_then(|f| {
        if !f.exists() {
            return None;
        }
        match crate::io::checkpoint::read::<shear::specimen::Specimen>(f, SPECIMEN_CACHE) {
            Ok((h, sp)) if serde_json::to_value(&cfg).is_ok_and(|c| c == h.config) => {
                Some((sp, format!("read from {}", f.display())))
            }
            Ok(_) => {
                log(format!(
                    "scenario {key}: {} holds another configuration: prepared again",
                    f.display()
                ));
                None
            }
            Err(e) => {
                log(format!("scenario {key}: cache not used: {e}"));
                None
            }
        }
    });
    let t0 = Instant::now();
    let (mut sp, origin) = match cached {
        Some(read) => read,
        None => {
            let materials = crate::io::config::materials("table1", base)?;
            let shapes = shear::grain_shapes(&cfg, base).map_err(|e| anyhow::anyhow!(e))?;
            log(format!(
                "scenario {key}: preparing and consolidating {what}"
            ));
            let mut quiet = |_: &str, _: f64| {};
            let mut sp = crate::parallel::stepping(|| -> anyhow::Result<_> {
                let mut sp = shear::prepare(&cfg, &shapes, &materials, &mut quiet)
                    .map_err(|e| anyhow::anyhow!(e))?;
                shear::consolidate(&cfg, &mut sp, &mut quiet).map_err(|e| anyhow::anyhow!(e))?;
                Ok(sp)
            })?;
            let mut origin = format!(
                "prepared and consolidated in {:.0} s",
                t0.elapsed().as_secs_f64()
            );
            if let Some(f) = &file {
                let written = std::fs::create_dir_all(f.parent().unwrap_or(Path::new(".")))
                    .map_err(|e| e.to_string())
                    .and_then(|_| {
                        crate::io::checkpoint::write(
                            f,
                            SPECIMEN_CACHE,
                            0,
                            "consolidated",
                            0.0,
                            &cfg,
                            &sp,
                        )
                        .map_err(|e| e.to_string())
                    });
                match written {
                    // Read back, so a first run and a cached run time the same state.
                    Ok(_) => match crate::io::checkpoint::read(f, SPECIMEN_CACHE) {
                        Ok((_, back)) => {
                            sp = back;
                            origin += &format!(", cached in {}", f.display());
                        }
                        Err(e) => log(format!(
                            "note: the cache {} cannot be read back: {e}",
                            f.display()
                        )),
                    },
                    Err(e) => log(format!(
                        "note: could not write the cache {}: {e}",
                        f.display()
                    )),
                }
            }
            (sp, origin)
        }
    };
    let (_, _, _, h0, _) = shear::composition(&sp);
    crate::scenario::shear::specimen::set_split(&mut sp.world, &sp.walls, 0.5 * h0);
    let v = cfg.loading.shear_velocity.0;
    for &k in &sp.walls.lower() {
        sp.world.walls[k].motion = WallMotion::Velocity(Vec3::new(v, 0.0, 0.0));
        sp.world.walls[k].vel = Vec3::new(v, 0.0, 0.0);
    }
    let d = cfg.box_.diameter.0;
    let target = cfg.loading.normal_stress.0 * std::f64::consts::PI * 0.25 * d * d;
    log(format!(
        "scenario {key}: {what}: specimen {origin} ({} spheres, {} bodies, {} fibres, dt {:.3e} s set by {})",
        sp.world.state.spheres.len(),
        sp.world.state.bodies.len(),
        sp.world.fibres.len(),
        sp.world.params.dt,
        sp.dt_what
    ));
    Ok(Scenario {
        key,
        title: format!(
            "{key}: {what} (sand clumps + fibres, servo at {:.0} kPa, {} spheres, dt {:.2e} s)",
            cfg.loading.normal_stress.0 / 1e3,
            sp.world.state.spheres.len(),
            sp.world.params.dt
        ),
        servo: Some((sp.walls.top, target)),
        dt_bound: Some(sp.dt_critical),
        world: sp.world,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A direct shear small enough to prepare in seconds (one layer in a 6 × 3 mm box).
    const TINY: &str = "preset = \"mini\"\nname = \"bench-cache\"\n[box]\ndiameter = \"6 mm\"\nheight = \"3 mm\"\n[specimen]\nlayers = 1\n[loading]\ncompaction_velocity = \"2 m/s\"\n";

    fn bytes(w: &World) -> Vec<u8> {
        rmp_serde::to_vec(w).expect("a world encodes")
    }

    /// The prepared specimen read from the cache is the one a run without the cache prepares,
    /// to the bit; a damaged cache file or one of another configuration is not used (the
    /// specimen is prepared again and the cache rewritten), and nothing panics.
    #[test]
    fn a_cached_specimen_is_the_prepared_one_bit_for_bit() {
        let base = Path::new(env!("CARGO_MANIFEST_DIR"));
        let dir =
            std::env::temp_dir().join(format!("sandrubber-bench-cache-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        let mut said = Vec::new();
        let run = |text: &str, cache: Option<&Path>, said: &mut Vec<String>| {
            let mut log = |s: String| said.push(s);
            shear_step('T', text, "tiny shear", base, cache, &mut log).expect("tiny shear builds")
        };
        let fresh = run(TINY, None, &mut said);
        let first = run(TINY, Some(&dir), &mut said);
        assert!(said.last().unwrap().contains("cached in"), "{said:?}");
        let cached = run(TINY, Some(&dir), &mut said);
        assert!(said.last().unwrap().contains("read from"), "{said:?}");
        assert_eq!(bytes(&fresh.world), bytes(&first.world));
        assert_eq!(bytes(&fresh.world), bytes(&cached.world));
        assert_eq!(
            fresh.servo.map(|s| s.1.to_bits()),
            cached.servo.map(|s| s.1.to_bits())
        );
        // Another configuration under the same key: prepared again, the cache rewritten.
        let other = format!("{TINY}[run]\nseed = 2\n");
        let reseeded = run(&other, Some(&dir), &mut said);
        assert!(
            said.iter()
                .any(|s| s.contains("holds another configuration")),
            "{said:?}"
        );
        assert_ne!(bytes(&reseeded.world), bytes(&fresh.world));
        // A truncated file: refused by the checkpoint reader, prepared again.
        let file = dir.join("specimen_T.ckpt");
        let len = std::fs::metadata(&file).unwrap().len();
        std::fs::OpenOptions::new()
            .write(true)
            .open(&file)
            .unwrap()
            .set_len(len / 2)
            .unwrap();
        let again = run(&other, Some(&dir), &mut said);
        assert!(
            said.iter().any(|s| s.contains("cache not used")),
            "{said:?}"
        );
        assert_eq!(bytes(&again.world), bytes(&reseeded.world));
        let _ = std::fs::remove_dir_all(&dir);
    }
}
