//! Case 9, the mini direct shear: its specimen is made by our shear scenario
//! ([`crate::scenario::shear`]: layers placed and compacted, then consolidated under gravity,
//! friction and the servo-held normal stress), and only the shear stage is cross-checked.
//!
//! For each seed the consolidated specimen becomes a fresh world: the same bodies, positions and
//! velocities, the box walls with the split plane at mid-height, **no contact history** (the
//! exported state carries none, so both codes start with only the normal forces of the present
//! overlaps and re-mobilise friction in the first steps), the lower half (bottom plate, lower ring
//! and lower rim) moving in `+x` at the shear speed and the top plate driven by the PI servo of
//! [`crate::scenario::shear::servo`], whose law and constants are exported in `state.json`
//! (`servo`) for the YADE script to apply with the same arithmetic.

use crate::engine::wall::WallMotion;
use crate::engine::world::{MaterialTable, World};
use crate::engine::Vec3;
use crate::scenario::shear::{self, config::ShearConfig, servo, specimen::BoxWalls};
use serde::Serialize;
use std::f64::consts::PI;

/// The shear run of case 9 (our `shear` run-file format over the `mini` preset):
/// `scenarios/shear_case9.toml`, which says what is scaled and what is kept. The same file is the
/// model config `sandrubber compare` uses against the case's YADE measurements
/// (`reference/mini_shear_rolling/`), so both build the same specimen from the same recipe. Its
/// `materials` entry (a path for `compare`) is not read here: the case uses [`MATERIALS`].
pub const RUN: &str = include_str!("../../scenarios/shear_case9.toml");

/// The laws of case 9: `materials/case9_yade.toml` (Table 1 sand with the stiffness rule
/// `"yade"`, `kn = 2·E*·r1·r2/(r1 + r2)`, wall `kn = E*·r`, which YADE's Ip2 reproduces from
/// material parameters, `yade_map`; frictionless walls of the sand's stiffness).
pub const MATERIALS: &str = include_str!("../../materials/case9_yade.toml");

/// Rows recorded per run (the shear is `γ_max·D/(v·dt)` steps): the probes are instants, and a
/// single instant can catch one grain's impact on a ring (a spike of the size of τ itself), so the
/// curves are compared as means over bins of many rows (`Kind::Curves`).
pub const ROWS: u64 = 1000;

/// The servo of the top plate as `state.json` exports it (`servo`):
///
/// ```text
/// every GAIN_EVERY steps (from the first):  Σkn = sum of kn over the plate's touching contacts,
///                                           kp = α/(Σkn·dt)   (kept when Σkn = 0)
/// e = F_z − target   (F_z: force of the grains on the plate, +z)
/// ki = kp/(integral_steps·dt),  I += e·dt,  I = clamp(I, ±v_max/ki)
/// v_z = clamp(kp·e + ki·I, ±v_max)   set between the forces and the integration of the step
/// ```
#[derive(Debug, Clone, Serialize)]
pub struct ServoExport {
    pub wall: usize,
    /// Target force on the plate, N (σn·πD²/4).
    pub target: f64,
    pub v_max: f64,
    pub alpha: f64,
    pub integral_steps: f64,
    pub gain_every: u64,
}

/// A specimen ready for the compared shear stage.
pub struct Prepared {
    pub world: World,
    pub steps: u64,
    pub record_every: u64,
    pub servo: ServoExport,
    pub walls: BoxWalls,
    /// Nominal area `πD²/4`, m², and the diameter `D`, m.
    pub area: f64,
    pub diameter: f64,
    pub shear_velocity: f64,
}

/// The run config of case 9 for `seed` (the specimen's random placement).
pub fn config(seed: u64) -> ShearConfig {
    let mut cfg = shear::config::from_str(RUN, "<case mini_shear>").expect("the case's run parses");
    cfg.run.seed = seed;
    cfg
}

/// The material table of case 9.
pub fn materials() -> MaterialTable {
    crate::io::config::materials_from_str(MATERIALS, "<case mini_shear materials>")
        .expect("the case's materials parse")
}

/// Prepares and consolidates the specimen of `seed` with our engine and returns the world the
/// shear stage starts from (see the module docs).
pub fn prepare(seed: u64) -> Result<Prepared, String> {
    let cfg = config(seed);
    let mats = materials();
    let shapes = shear::grain_shapes(&cfg, std::path::Path::new("."))?;
    let mut quiet = |_: &str, _: f64| {};
    let mut sp = shear::prepare(&cfg, &shapes, &mats, &mut quiet)?;
    shear::consolidate(&cfg, &mut sp, &mut quiet)?;
    let (_, _, _, h0, _) = shear::composition(&sp);
    shear::specimen::set_split(&mut sp.world, &sp.walls, 0.5 * h0);
    let old = sp.world;
    let mut walls = old.walls.clone();
    let v = cfg.loading.shear_velocity.0;
    for (k, w) in walls.iter_mut().enumerate() {
        w.displacement = Vec3::zeros();
        w.force = Vec3::zeros();
        w.moment = Vec3::zeros();
        let (motion, vel) = if sp.walls.lower().contains(&k) {
            (
                WallMotion::Velocity(Vec3::new(v, 0.0, 0.0)),
                Vec3::new(v, 0.0, 0.0),
            )
        } else {
            (WallMotion::Fixed, Vec3::zeros())
        };
        w.motion = motion;
        w.vel = vel;
    }
    let mut state = old.state.clone();
    let b = &mut state.bodies;
    for k in 0..b.len() {
        b.pos0[k] = b.pos[k];
    }
    let world = World::new(state, walls, old.materials.clone(), old.params.clone());
    let d = cfg.box_.diameter.0;
    let dt = world.params.dt;
    let steps = (cfg.loading.max_shear_strain * d / v / dt).ceil() as u64;
    let area = PI * 0.25 * d * d;
    Ok(Prepared {
        world,
        steps,
        record_every: (steps / ROWS).max(1),
        servo: ServoExport {
            wall: sp.walls.top,
            target: cfg.loading.normal_stress.0 * area,
            v_max: 1.0,
            alpha: servo::ALPHA,
            integral_steps: servo::INTEGRAL_STEPS,
            gain_every: servo::GAIN_EVERY,
        },
        walls: sp.walls,
        area,
        diameter: d,
        shear_velocity: v,
    })
}
