//! The cylindrical direct-shear test of sand–rubber mixtures (paper §3.1, §4): specimen
//! preparation in compacted layers, servo-held normal stress, shearing by the lower ring, and every
//! macro and micro output of the paper.
//!
//! Stages: [`prepare`] (layers, compaction; gravity and friction off), [`consolidate`] (gravity and
//! friction on, the top plate servo-controlled to σn until the specimen is at rest), [`shear`]
//! (the lower ring and bottom plate move in +x at constant speed while the servo holds σn). The
//! caller ([`run`]) records rows and writes the outputs (see [`report`]).
//!
//! Conventions: shear strain `γ = u/D` (lateral displacement of the lower ring over the box
//! diameter); shear stress `τ = F_x/A`, `F_x` the x force the grains exert on the fixed upper
//! ring, `A = πD²/4` the nominal area (an area-corrected column uses the overlap of the two
//! circles); volumetric strain `εv = Δh/h₀`, `Δh` the rise of the top plate since the start of
//! shearing and `h₀` the specimen height then: **dilation positive**.

pub mod calibrate;
pub mod config;
pub mod diagnose;
pub mod lab;
pub mod measure;
pub mod report;
pub mod servo;
pub mod specimen;

use crate::engine::wall::{WallMotion, WallShape};
use crate::engine::world::World;
use crate::engine::Vec3;
use config::{ShearConfig, Variant};
use specimen::{AdaptiveSteps, BodyInfo, BoxWalls, GrainShape, LayerReport, Specimen};
use std::f64::consts::PI;

/// Progress callback: `(stage, fraction done)`.
pub type Progress<'a> = &'a mut (dyn FnMut(&str, f64) + Send);

/// Root-mean-square body speed, m/s (a scale-free "at rest" test).
pub fn rms_speed(w: &World) -> f64 {
    let b = &w.state.bodies;
    if b.is_empty() {
        return 0.0;
    }
    (b.vel.iter().map(|v| v.norm_squared()).sum::<f64>() / b.len() as f64).sqrt()
}

fn plate_z(w: &World, walls: &BoxWalls) -> f64 {
    match &w.walls[walls.top].shape {
        WallShape::Plane { point, .. } => point.z,
        _ => f64::NAN,
    }
}

fn set_plate_z(w: &mut World, walls: &BoxWalls, z: f64) {
    if let WallShape::Plane { point, .. } = &mut w.walls[walls.top].shape {
        point.z = z;
    }
    w.rebuild_lists();
}

/// The box of the run of `cfg` (full height, rims for its largest shear displacement and
/// spheres) and the smallest sphere radius that can occur in it (the skins are fractions of it).
fn run_box(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    wall: u16,
) -> (Vec<crate::engine::wall::Wall>, BoxWalls, f64) {
    let s = &cfg.specimen;
    let d = cfg.box_.diameter.0;
    let fibre_r = 0.5 * cfg.fibre.width.0;
    let r_max = (0.5 * s.grain_size_max.0).max(fibre_r);
    let u_max = cfg.loading.max_shear_strain * d;
    let (walls, ids) = specimen::box_walls(d, cfg.box_.height.0, u_max, r_max, wall);
    let r_min_template = shapes
        .iter()
        .flat_map(|g| g.spheres.iter().map(|s| s.1))
        .fold(f64::INFINITY, f64::min);
    let r_min = match s.variant {
        Variant::Clumps => r_min_template * s.grain_size_min.0,
        _ => 0.4 * s.grain_size_min.0,
    }
    .min(fibre_r);
    (walls, ids, r_min)
}

/// The indices of the `sand`, `rubber` and `wall` materials.
fn material_indices(m: &crate::engine::world::MaterialTable) -> Result<(u16, u16, u16), String> {
    let get = |n: &str| {
        m.index(n)
            .ok_or_else(|| format!("the material table has no '{n}'"))
    };
    Ok((get("sand")?, get("rubber")?, get("wall")?))
}

/// The critical time step of the run's bodies and what sets it (see [`specimen::critical_dt`]);
/// shared by the run and the estimate.
fn timestep(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
    (sand, rubber, wall): (u16, u16, u16),
    fibre_density: f64,
    bond: &crate::physics::bond::parallel_bond::BondParams,
) -> (f64, String) {
    let s = &cfg.specimen;
    specimen::critical_dt(
        materials,
        shapes,
        s.variant,
        s.grain_size_min.0,
        s.grain_size_max.0,
        sand,
        rubber,
        wall,
        0.5 * cfg.fibre.width.0,
        fibre_density,
        bond,
    )
}

/// The preparation between two layers: what a checkpoint keeps of it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Layering {
    pub world: World,
    pub info: Vec<BodyInfo>,
    pub layers: Vec<LayerReport>,
    /// Top of the last compacted layer.
    pub z_lo: f64,
    /// The insertion generator, where the next layer continues its sequence.
    pub rng: rand_pcg::Pcg64,
    /// Wall-clock seconds spent before this state was saved (for the summary's timing).
    pub wall_seconds: f64,
}

/// The material laws and fibre bond with the run's effects (`[effects]`) switched on; the grain
/// effects are applied separately ([`ShearConfig::with_grain_effects`]).
pub fn with_effects(
    cfg: &ShearConfig,
    materials: &crate::engine::world::MaterialTable,
    sand: u16,
    wall: u16,
) -> (
    crate::engine::world::MaterialTable,
    crate::physics::bond::parallel_bond::BondParams,
) {
    use crate::physics::effects::{apply_all, Grains, Model};
    let mut m = materials.clone();
    let mut bond = crate::physics::bond::parallel_bond::BondParams::default();
    let mut grains = Grains {
        clumps: cfg.specimen.variant == Variant::Clumps,
        distance: cfg.shapes.distance,
    };
    apply_all(
        &cfg.active,
        &mut Model {
            materials: &mut m,
            bond: &mut bond,
            grains: &mut grains,
            sand,
            wall,
        },
    );
    // Mass scaling (`run.mass_scaling`, a numerical option for quasi-static runs, never a
    // default): every density times f, so the critical step and the time step grow by √f;
    // [`consolidate`] divides gravity by f so the weights are unchanged. The inertial number
    // grows by √f too, and the summary reports it.
    for rho in &mut m.density {
        *rho *= cfg.run.mass_scaling;
    }
    (m, bond)
}

/// Prepares the specimen layer by layer (see [`specimen`]).
pub fn prepare(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
    progress: Progress,
) -> Result<Specimen, String> {
    prepare_resumable(cfg, shapes, materials, progress, None, &mut |_| Ok(()))
}

/// [`prepare`] from the state `start` left after some layers (or from the empty box), calling
/// `after_layer` with the state after each layer (where a checkpoint can be taken).
pub fn prepare_resumable(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
    progress: Progress,
    start: Option<Layering>,
    after_layer: &mut dyn FnMut(&Layering) -> Result<(), String>,
) -> Result<Specimen, String> {
    let t_start = std::time::Instant::now();
    let (sand, rubber, wall) = material_indices(materials)?;
    let d = cfg.box_.diameter.0;
    let h = cfg.box_.height.0;
    let s = &cfg.specimen;
    let (effect_materials, bond) = with_effects(cfg, materials, sand, wall);
    let materials = &effect_materials;
    let mut builder = specimen::Builder::new(cfg, shapes, materials.density[rubber as usize]);
    let (dt_c, what) = timestep(
        cfg,
        shapes,
        materials,
        (sand, rubber, wall),
        builder.fibre_density,
        &bond,
    );
    let dt = cfg.run.dt_safety * dt_c;
    let adaptive = cfg.run.dt_rule == config::DtRule::Adaptive;
    let (walls_v, walls, r_min) = run_box(cfg, shapes, wall);
    // The compaction's skin (`run.compaction_skin`), set again on a resumed state (whose
    // checkpoint may have been written with another); the run's own from consolidation on.
    let compaction_skin = cfg.run.compaction_skin * r_min;
    let mut st = match start {
        Some(mut st) => {
            builder.rng = st.rng.clone();
            st.world.set_skin(compaction_skin);
            st
        }
        None => Layering {
            world: specimen::empty_world(
                walls_v,
                materials.clone(),
                dt,
                cfg.run.damping,
                compaction_skin,
                bond,
            ),
            info: Vec::new(),
            layers: Vec::new(),
            z_lo: 0.0,
            rng: builder.rng.clone(),
            wall_seconds: 0.0,
        },
    };
    let wall_before = st.wall_seconds;
    let area = PI * 0.25 * d * d;
    let v_c = cfg.loading.compaction_velocity.0;
    for k in st.layers.len() as u32..s.layers {
        let Layering {
            world,
            info,
            layers,
            z_lo,
            ..
        } = &mut st;
        progress(
            &format!("layer {}/{}: placing", k + 1, s.layers),
            k as f64 / s.layers as f64,
        );
        let (ng, nf, z_hi) = builder.add_layer(world, info, k, *z_lo, sand, rubber)?;
        let dt_is = if adaptive {
            format!("dt set at every build of the near lists from their pairs, at least the bound's {dt:.2e} s set by {what}")
        } else {
            format!("dt {dt:.2e} s, set by {what}")
        };
        progress(
            &format!(
                "layer {}/{}: {ng} grains, {nf} fibres placed up to {:.2} mm; compacting ({dt_is})",
                k + 1,
                s.layers,
                z_hi * 1e3,
            ),
            (k as f64 + 0.1) / s.layers as f64,
        );
        let target = h * (k + 1) as f64 / s.layers as f64;
        set_plate_z(world, &walls, z_hi + 1e-3 * r_min);
        world.walls[walls.top].motion = WallMotion::Velocity(Vec3::new(0.0, 0.0, -v_c));
        world.walls[walls.top].vel = Vec3::new(0.0, 0.0, -v_c);
        let travel = z_hi - target;
        let max_steps = compaction_cap(travel, v_c, dt);
        // The plate is servo-driven towards the cap force at no more than the compaction speed:
        // it descends at that speed while the layer is loose, slows as the packing resists, and
        // holds at the cap if the layer jams above its target. (Stopping at the first instant the
        // cap is exceeded would stop it at an impact, long before the layer is compact.)
        let mut servo = servo::Servo::new(cfg.loading.compaction_stress_cap.0 * area, v_c);
        let (mut steps, mut jammed, mut moving) = (0u64, false, true);
        let mut still = 0u64;
        let mut window = Vec::new();
        // `run.dt_rule = "adaptive"`: the step is set at every build of the near lists, and the
        // cap is on the simulated time the bound's step would have taken.
        let mut adapt = adaptive.then(|| Adapt::new(dt, dt_c, max_steps));
        while match &adapt {
            None => steps < max_steps,
            Some(a) => a.within_cap(),
        } {
            world.compute_forces();
            if let Some(a) = &mut adapt {
                a.after_forces(world, cfg.run.dt_safety);
            }
            if moving {
                servo.apply(world, walls.top);
                let z = plate_z(world, &walls);
                window.push(world.walls[walls.top].force.z);
                if z <= target {
                    moving = false;
                } else if window.len() >= 1000 {
                    // Jammed: over the last 1000 steps the mean force is within 2 % of the cap
                    // and the plate has all but stopped (below 1 % of the compaction speed).
                    let mean = window.iter().sum::<f64>() / window.len() as f64;
                    window.clear();
                    if (mean / servo.target - 1.0).abs() < 0.02
                        && world.walls[walls.top].vel.norm() < 0.01 * v_c
                    {
                        jammed = true;
                        moving = false;
                    }
                }
                if !moving {
                    world.walls[walls.top].motion = WallMotion::Fixed;
                    world.walls[walls.top].vel = Vec3::zeros();
                }
            }
            world.integrate();
            steps += 1;
            if steps.is_multiple_of(64) {
                crate::engine::health::check(world).map_err(|b| format!("layer {}: {b}", k + 1))?;
            }
            if !moving {
                still += 1;
                // At rest: rms speed below 1 % of the compaction speed, after at least 1000 steps.
                if still > 1000 && still.is_multiple_of(200) && rms_speed(world) < 0.01 * v_c {
                    break;
                }
            }
            if steps % 500 == 0 {
                progress(
                    &format!("layer {}/{}: compacting", k + 1, s.layers),
                    (k as f64 + 0.5) / s.layers as f64,
                );
            }
        }
        if moving {
            // Out of steps while still moving: report it as not having reached its target.
            jammed = plate_z(world, &walls) > target;
        }
        let reached = plate_z(world, &walls);
        // The next layer's first step, consolidation and the estimate start from the bound's.
        let adaptive_steps = adapt.map(|a| {
            world.params.dt = dt;
            AdaptiveSteps {
                dt_min: a.dt_min,
                dt_max: a.dt_max,
                dt_mean: a.elapsed / steps.max(1) as f64,
                floored_builds: a.floored,
            }
        });
        layers.push(LayerReport {
            layer: k + 1,
            grains: ng,
            fibres: nf,
            target_height_m: target,
            reached_height_m: reached,
            jammed,
            insertion_top_m: z_hi,
            steps,
            adaptive_steps,
        });
        let l = layers.last().expect("pushed above");
        progress(
            &format!(
                "layer {}/{}: {} steps, plate at {:.3} mm (target {:.3} mm){}",
                k + 1,
                s.layers,
                l.steps,
                reached * 1e3,
                target * 1e3,
                l.adaptive_steps.map_or(String::new(), |a| format!(", {a}"))
            ),
            (k + 1) as f64 / s.layers as f64,
        );
        *z_lo = reached;
        st.rng = builder.rng.clone();
        st.wall_seconds = wall_before + t_start.elapsed().as_secs_f64();
        after_layer(&st)?;
    }
    let Layering {
        mut world,
        info,
        layers,
        ..
    } = st;
    world.set_skin(cfg.run.skin * r_min);
    let mut final_materials = materials.clone();
    let mu_r = match (s.rolling_resistance, s.variant) {
        (Some(m), _) => Some(m),
        (None, Variant::SpheresRolling) => Some(0.05),
        _ => None,
    };
    if let Some(m) = mu_r {
        final_materials = specimen::with_rolling(&final_materials, sand, m);
    }
    Ok(Specimen {
        world,
        walls,
        bodies: info,
        layers,
        sand_material: sand,
        rubber_material: rubber,
        final_materials,
        dt_critical: dt_c,
        dt_what: what,
        fibre_density: builder.fibre_density,
    })
}

/// `run.dt_rule = "adaptive"` during one layer's compaction: the step is set again whenever
/// the near lists have been built (with the Verlet lists or on their own), from every pair they
/// hold ([`crate::engine::timestep::of_near`]), and never below the bound's. No pair outside
/// them can touch before their next build (the engine's own guarantee, on which its kernels
/// rely), so each step is stable by construction until the next is set.
struct Adapt {
    /// The bound's critical step.
    bound_critical: f64,
    /// The simulated time of the layer's steps so far, and the most it may take: its step cap
    /// at the bound's step.
    elapsed: f64,
    cap: f64,
    /// The list builds counted when the step was last set.
    builds: (u64, u64),
    /// The smallest and largest step taken, and the builds at which the near pairs' step was
    /// below the bound's (then the bound's is taken, as under `"bound"`).
    dt_min: f64,
    dt_max: f64,
    floored: u64,
}

impl Adapt {
    fn new(bound: f64, bound_critical: f64, max_steps: u64) -> Self {
        Adapt {
            bound_critical,
            elapsed: 0.0,
            cap: max_steps as f64 * bound,
            // Never a count: the layer's first step sets the step whatever happens.
            builds: (u64::MAX, u64::MAX),
            dt_min: f64::INFINITY,
            dt_max: 0.0,
            floored: 0,
        }
    }

    fn within_cap(&self) -> bool {
        self.elapsed < self.cap
    }

    /// After the step's forces, whose lists the next steps use until they are built again: a
    /// new step if they were built at this one (or it is the layer's first).
    fn after_forces(&mut self, w: &mut World, safety: f64) {
        let builds = (w.stats.rebuilds, w.stats.near_builds);
        if builds == self.builds {
            self.elapsed += w.params.dt;
            return;
        }
        self.builds = builds;
        let critical = crate::engine::timestep::of_near(w).map(|c| c.dt);
        if critical.is_some_and(|c| c < self.bound_critical) {
            self.floored += 1;
        }
        let dt = safety * critical.map_or(self.bound_critical, |c| c.max(self.bound_critical));
        w.params.dt = dt;
        self.dt_min = self.dt_min.min(dt);
        self.dt_max = self.dt_max.max(dt);
        self.elapsed += dt;
    }
}

/// Solid volume, rubber mass fraction, porosity (true solid volume), height, and the porosity
/// as PFC counts it for clumps (summed member-sphere volumes), at the current plate height.
pub fn composition(sp: &Specimen) -> (f64, f64, f64, f64, f64) {
    let w = &sp.world;
    let (mut vs, mut vp, mut ms, mut mr) = (0.0, 0.0, 0.0, 0.0);
    for (b, inf) in sp.bodies.iter().enumerate() {
        vs += inf.volume;
        vp += inf.pebble_volume;
        if inf.rubber {
            mr += w.state.bodies.mass[b];
        } else {
            ms += w.state.bodies.mass[b];
        }
    }
    let d = match &w.walls[sp.walls.lower_ring].shape {
        WallShape::Cylinder { radius, .. } => 2.0 * radius,
        _ => f64::NAN,
    };
    let h = plate_z(w, &sp.walls);
    let v = PI * 0.25 * d * d * h;
    (vs, mr / (mr + ms), 1.0 - vs / v, h, 1.0 - vp / v)
}

/// The most steps a layer's compaction takes: three times the plate's travel at the compaction
/// speed `v_c`, plus 60,000 steps to come to rest.
fn compaction_cap(travel: f64, v_c: f64, dt: f64) -> u64 {
    (3.0 * travel.max(0.0) / v_c / dt) as u64 + 60_000
}

/// The most steps the consolidation takes: 30 ms of simulated time, × √f under mass scaling f
/// (heavier grains settle more slowly by that factor), so the same number of steps as with real
/// masses.
fn consolidation_cap(mass_scaling: f64, dt: f64) -> u64 {
    (0.03 * mass_scaling.sqrt() / dt) as u64
}

/// Gravity and friction on; the servo brings the top plate to σn and the specimen to rest.
pub fn consolidate(
    cfg: &ShearConfig,
    sp: &mut Specimen,
    progress: Progress,
) -> Result<u64, String> {
    let d = cfg.box_.diameter.0;
    let area = PI * 0.25 * d * d;
    let target = cfg.loading.normal_stress.0 * area;
    let w = &mut sp.world;
    // Under mass scaling the weights stay those of the real densities.
    let f = cfg.run.mass_scaling;
    w.params.gravity = Vec3::new(0.0, 0.0, -9.81 / f);
    w.set_materials(sp.final_materials.clone());
    if cfg.run.dt_rule.from_contacts() {
        contact_step(cfg, sp, progress);
    }
    let w = &mut sp.world;
    let mut servo = servo::Servo::new(target, 1.0);
    let dt = w.params.dt;
    let max_steps = consolidation_cap(f, dt);
    let mut steps = 0u64;
    let mut window = Vec::new();
    let mut last = (f64::NAN, f64::NAN);
    while steps < max_steps {
        w.compute_forces();
        servo.apply(w, sp.walls.top);
        w.integrate();
        steps += 1;
        if steps.is_multiple_of(64) {
            crate::engine::health::check(w).map_err(|b| format!("consolidation: {b}"))?;
        }
        window.push(w.walls[sp.walls.top].force.z);
        if window.len() >= 2000 {
            let mean = window.iter().sum::<f64>() / window.len() as f64;
            window.clear();
            // Settled: the window-mean plate force within 1 % of the target and the grains
            // nearly at rest (rms speed below 2 % of the shear speed; under gravity, local damping
            // lets a packing creep slowly rather than stop, see tests/deposition.rs).
            let v = rms_speed(w);
            if ((mean - target) / target).abs() < 0.01
                && v < 0.02 * cfg.loading.shear_velocity.0
                && steps > 10_000
            {
                break;
            }
            progress("consolidation", steps as f64 / max_steps as f64);
            last = (mean / target - 1.0, v);
        }
    }
    progress(
        &format!(
            "consolidated in {steps} steps: plate force {:+.2} % off target, rms speed {:.2e} m/s",
            100.0 * last.0,
            last.1
        ),
        1.0,
    );
    Ok(steps)
}

/// `run.dt_rule = "contacts"`: the time step from the contacts touching now (the prepared
/// specimen, friction on), never below the bound's; the critical step and what sets it are those
/// of the run from here on.
fn contact_step(cfg: &ShearConfig, sp: &mut Specimen, progress: Progress) {
    let bound = sp.dt_critical;
    let Some(c) = crate::engine::timestep::of_contacts(&sp.world) else {
        progress(
            "dt rule \"contacts\": no body touches anything; the bound's time step is kept",
            0.0,
        );
        return;
    };
    if c.dt <= bound {
        progress(
            &format!(
                "dt rule \"contacts\": the contacts' critical step {:.3e} s is not above the bound's {bound:.3e} s; the bound's is kept",
                c.dt
            ),
            0.0,
        );
        return;
    }
    sp.dt_what = format!(
        "the contacts at the start of consolidation: body {} ({} touching contacts and bonds on {} member spheres, its {}), {:.2} × the bound {bound:.3e} s set by {}",
        c.body,
        c.contacts,
        c.members,
        if c.rotation { "rotation" } else { "translation" },
        c.dt / bound,
        sp.dt_what
    );
    sp.dt_critical = c.dt;
    sp.world.params.dt = cfg.run.dt_safety * c.dt;
    progress(
        &format!(
            "dt rule \"contacts\": time step {:.3e} s from here on, set by {}",
            sp.world.params.dt, sp.dt_what
        ),
        0.0,
    );
}

/// The inertial number `I = γ̇·d̄·√(ρ_s/σn)` with `γ̇ = v/h` (the whole specimen height: a lower
/// bound on the strain rate in the band, so the band's own I is a few times larger).
pub fn inertial_number(cfg: &ShearConfig, h: f64, rho: f64) -> f64 {
    let v = cfg.loading.shear_velocity.0;
    let dbar = 0.5 * (cfg.specimen.grain_size_min.0 + cfg.specimen.grain_size_max.0);
    v / h * dbar * (rho / cfg.loading.normal_stress.0).sqrt()
}

/// Everything a finished test yields.
pub struct Outcome {
    pub rows: Vec<measure::Row>,
    pub specimen: specimen::Specimen,
    pub prep: report::Preparation,
    pub features: crate::analysis::curve::Features,
    pub servo: measure::ServoStats,
    pub rose_start: Vec<usize>,
    pub rose_end: Vec<usize>,
    pub wall_seconds: f64,
    pub sphere_steps_per_second: f64,
    /// Fibre bonds intact at the end.
    pub bonds_intact_end: usize,
    /// `run.dt_rule = "contacts"`: the largest ratio of the time step to the critical step of the
    /// contacts of the moment over the shear's checks (every [`config::DT_CHECK_STEPS`] steps
    /// and at the end); `None` under the bound.
    pub dt_check: Option<f64>,
}

/// The shear stage at the top of step `k` (before that step's forces): what a checkpoint keeps of
/// it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Shearing {
    pub specimen: Specimen,
    pub prep: report::Preparation,
    pub k: u64,
    pub rows: Vec<measure::Row>,
    pub probe: measure::Probe,
    pub tally: measure::ServoTally,
    pub servo: servo::Servo,
    pub rose_start: Vec<usize>,
    /// Wall-clock seconds of the whole run and of the shear stage before this state was saved.
    pub wall_seconds: f64,
    pub shear_seconds: f64,
    /// `run.dt_rule = "contacts"`: the largest ratio of the time step to the critical step of
    /// the contacts of the moment seen so far in the shear (0 before the first check).
    #[serde(default)]
    pub dt_check: f64,
}

/// A run between two of its steps, from which it can continue: during the preparation (between
/// layers) or during the shear.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub enum RunState {
    Layering(Box<Layering>),
    Shearing(Box<Shearing>),
}

/// A borrowed [`RunState`], as handed to the checkpoint callback (same encoding).
#[derive(Debug, serde::Serialize)]
pub enum RunStateRef<'a> {
    Layering(&'a Layering),
    Shearing(&'a Shearing),
}

impl RunStateRef<'_> {
    /// Step counter and a readable stage name.
    pub fn describe(&self, cfg: &ShearConfig) -> (u64, String, f64) {
        match self {
            RunStateRef::Layering(l) => (
                l.world.step,
                format!("layer {}/{} done", l.layers.len(), cfg.specimen.layers),
                l.world.time,
            ),
            RunStateRef::Shearing(s) => (s.k, format!("shear step {}", s.k), s.specimen.world.time),
        }
    }
}

/// Where and how often a run saves its state.
pub struct Checkpoints<'a> {
    /// Shear steps between two saves; the state is also saved after each layer and at the start
    /// of the shear (after consolidation). 0: never.
    pub every: u64,
    pub save: &'a mut dyn FnMut(RunStateRef) -> Result<(), String>,
}

/// Runs the whole test; `frame` is called with the world at the VTK instants (start of shear and
/// evenly in strain), so the caller decides where frames go.
pub fn run(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
    progress: Progress,
    frame: &mut dyn FnMut(&World, usize) -> Result<(), String>,
) -> Result<Outcome, String> {
    let mut none = |_: RunStateRef| Ok(());
    let ck = Checkpoints {
        every: 0,
        save: &mut none,
    };
    run_resumable(cfg, shapes, materials, progress, frame, ck, None).map_err(|e| e.to_string())
}

/// Why a run stopped early.
#[derive(Debug, Clone)]
pub enum RunError {
    Failed(String),
    /// The state blew up during the shear (see [`crate::engine::health`]); the rows recorded so
    /// far are kept for the caller to write.
    BlowUp {
        message: String,
        rows: Vec<measure::Row>,
    },
}

impl From<String> for RunError {
    fn from(s: String) -> Self {
        RunError::Failed(s)
    }
}

impl std::fmt::Display for RunError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            RunError::Failed(s) | RunError::BlowUp { message: s, .. } => f.write_str(s),
        }
    }
}

/// [`run`] with checkpoints, continuing from `resume` if given. A run resumed from a state saved
/// by an earlier (killed) run of the same configuration ends bit-identical to an uninterrupted
/// run: the state holds everything the remaining steps read, and nothing depends on wall-clock
/// time or on the number of threads.
pub fn run_resumable(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
    progress: Progress,
    frame: &mut dyn FnMut(&World, usize) -> Result<(), String>,
    ck: Checkpoints,
    resume: Option<RunState>,
) -> Result<Outcome, RunError> {
    let t0 = std::time::Instant::now();
    let every_ck = ck.every;
    let save = ck.save;
    let mut st = match resume {
        Some(RunState::Shearing(st)) => *st,
        other => {
            let start = match other {
                Some(RunState::Layering(l)) => Some(*l),
                _ => None,
            };
            let mut after_layer = |l: &Layering| {
                if every_ck > 0 {
                    save(RunStateRef::Layering(l))
                } else {
                    Ok(())
                }
            };
            let wall_before = start.as_ref().map_or(0.0, |l| l.wall_seconds);
            let t_prep = std::time::Instant::now();
            let sp = prepare_resumable(cfg, shapes, materials, progress, start, &mut after_layer)?;
            let mut st = start_shear(cfg, materials, sp, progress)?;
            st.wall_seconds = wall_before + t_prep.elapsed().as_secs_f64();
            if every_ck > 0 {
                save(RunStateRef::Shearing(&st))?;
            }
            st
        }
    };
    let wall_before = st.wall_seconds - t0.elapsed().as_secs_f64();
    let shear_before = st.shear_seconds;
    let d = cfg.box_.diameter.0;
    let v = cfg.loading.shear_velocity.0;
    let dt = st.specimen.world.params.dt;
    let total = (cfg.loading.max_shear_strain * d / v / dt).ceil() as u64;
    let every = row_every(cfg, dt);
    let nframes = cfg.run.vtk_frames.max(1) as u64;
    let frame_every = (total / nframes).max(1);
    let k_resume = st.k;
    let t_shear = std::time::Instant::now();
    while st.k <= total {
        let k = st.k;
        if every_ck > 0 && k > k_resume && k.is_multiple_of(every_ck) {
            st.wall_seconds = wall_before + t0.elapsed().as_secs_f64();
            st.shear_seconds = shear_before + t_shear.elapsed().as_secs_f64();
            save(RunStateRef::Shearing(&st))?;
        }
        let Shearing {
            specimen: sp,
            rows,
            probe,
            tally,
            servo,
            rose_start,
            dt_check,
            ..
        } = &mut st;
        let w = &mut sp.world;
        w.compute_forces();
        servo.apply(w, sp.walls.top);
        if k > 0 {
            probe.accumulate(w);
        }
        if k % every == 0 || k == total {
            rows.push(probe.row(w));
        }
        if k == 0 {
            *rose_start = crate::analysis::fabric::rose(&crate::analysis::fabric::samples(w), 18);
        }
        if k % frame_every == 0 || k == total {
            frame(w, (k / frame_every) as usize)?;
        }
        tally.sample(w, sp.walls.top);
        if k < total {
            w.integrate();
        }
        if k % 64 == 63 {
            if let Err(b) = crate::engine::health::check(w) {
                return Err(RunError::BlowUp {
                    message: format!("shear: {b}"),
                    rows: std::mem::take(rows),
                });
            }
        }
        if cfg.run.dt_rule.from_contacts()
            && (k.is_multiple_of(config::DT_CHECK_STEPS) || k == total)
        {
            if let Some(c) = crate::engine::timestep::of_contacts(w) {
                *dt_check = dt_check.max(dt / c.dt);
            }
        }
        if k % 1000 == 0 {
            progress("shear", k as f64 / total as f64);
        }
        st.k += 1;
    }
    let shear_seconds = shear_before + t_shear.elapsed().as_secs_f64();
    let Shearing {
        specimen: sp,
        prep,
        rows,
        tally,
        rose_start,
        dt_check,
        ..
    } = st;
    let w = &sp.world;
    let rose_end = crate::analysis::fabric::rose(&crate::analysis::fabric::samples(w), 18);
    let g: Vec<f64> = rows.iter().map(|r| r.shear_strain).collect();
    let tau: Vec<f64> = rows.iter().map(|r| r.tau).collect();
    let ev: Vec<f64> = rows.iter().map(|r| r.volumetric_strain).collect();
    let features = crate::analysis::curve::features(&g, &tau, &ev, prep.height_m, d, 0.2, 0.1);
    let spheres = w.state.spheres.len() as f64;
    Ok(Outcome {
        rows,
        prep,
        features,
        servo: tally.stats(),
        rose_start,
        rose_end,
        wall_seconds: wall_before + t0.elapsed().as_secs_f64(),
        sphere_steps_per_second: spheres * total as f64 / shear_seconds.max(1e-9),
        bonds_intact_end: w.bonds_intact().0,
        dt_check: cfg.run.dt_rule.from_contacts().then_some(dt_check),
        specimen: sp,
    })
}

/// Shear steps between two rows of `shear.csv` (also the servo statistics' window).
fn row_every(cfg: &ShearConfig, dt: f64) -> u64 {
    let (d, v) = (cfg.box_.diameter.0, cfg.loading.shear_velocity.0);
    ((cfg.run.record_every_strain * d / v / dt).round() as u64).max(1)
}

/// Consolidation, the preparation report, and the shear stage set up at step 0.
fn start_shear(
    cfg: &ShearConfig,
    materials: &crate::engine::world::MaterialTable,
    mut sp: Specimen,
    progress: Progress,
) -> Result<Shearing, String> {
    let (_, _, porosity_compacted, h_compacted, pebble_compacted) = composition(&sp);
    let consolidation_steps = consolidate(cfg, &mut sp, progress)?;
    let (solid, mass_fraction, porosity, h0, pebble_porosity) = composition(&sp);
    let (bonds_intact, bonds) = sp.world.bonds_intact();
    let d = cfg.box_.diameter.0;
    let area = PI * 0.25 * d * d;
    let rho_s = materials.density[sp.sand_material as usize] * cfg.run.mass_scaling;
    let prep = report::Preparation {
        layers: sp.layers.clone(),
        grains: sp.bodies.iter().filter(|b| !b.rubber).count(),
        fibres: sp.world.fibres.len(),
        spheres: sp.world.state.spheres.len(),
        solid_volume_m3: solid,
        rubber_mass_fraction_target: cfg.specimen.rubber_fraction,
        rubber_mass_fraction: mass_fraction,
        porosity_target: cfg.specimen.porosity,
        porosity_counts: cfg.specimen.porosity_counts,
        pebble_porosity_after_compaction: pebble_compacted,
        pebble_porosity,
        porosity_after_compaction: porosity_compacted,
        height_after_compaction_m: h_compacted,
        porosity,
        height_m: h0,
        consolidation_steps,
        dt_s: sp.world.params.dt,
        dt_critical_s: sp.dt_critical,
        dt_set_by: sp.dt_what.clone(),
        inertial_number: inertial_number(cfg, h0, rho_s),
        mass_scaling: cfg.run.mass_scaling,
        fibre_sphere_density: sp.fibre_density,
        bonds,
        bonds_intact,
    };
    // Shear: the split plane goes to mid-height of the consolidated specimen.
    specimen::set_split(&mut sp.world, &sp.walls, 0.5 * h0);
    let w = &mut sp.world;
    for b in 0..w.state.bodies.len() {
        w.state.bodies.pos0[b] = w.state.bodies.pos[b];
    }
    let v = cfg.loading.shear_velocity.0;
    for &k in &sp.walls.lower() {
        w.walls[k].motion = WallMotion::Velocity(Vec3::new(v, 0.0, 0.0));
        w.walls[k].vel = Vec3::new(v, 0.0, 0.0);
    }
    let target = cfg.loading.normal_stress.0 * area;
    let dt = w.params.dt;
    let every = row_every(cfg, dt);
    let probe = measure::Probe::new(
        &sp.walls,
        area,
        d,
        h0,
        sp.sand_material,
        sp.rubber_material,
        &sp.bodies,
    );
    Ok(Shearing {
        specimen: sp,
        prep,
        k: 0,
        rows: Vec::new(),
        probe,
        tally: measure::ServoTally::new(target, every),
        servo: servo::Servo::new(target, 1.0),
        rose_start: Vec::new(),
        wall_seconds: 0.0,
        shear_seconds: 0.0,
        dt_check: 0.0,
    })
}

/// The grain shapes of a run, at unit equivalent diameter.
pub fn grain_shapes(cfg: &ShearConfig, base: &std::path::Path) -> Result<Vec<GrainShape>, String> {
    shapes::grain_shapes(cfg, base)
}

pub mod shapes;

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.bin";
/// Kind of run written into the checkpoint header.
const KIND: &str = "shear";

/// What a shear checkpoint holds besides its header (which holds the configuration): the grain
/// templates and materials the run uses (so a resumed run does not depend on files or caches that
/// may have changed), the VTK series written so far, and the run state.
#[derive(serde::Deserialize)]
struct Saved {
    shapes: Vec<GrainShape>,
    materials: crate::engine::world::MaterialTable,
    pvd: Vec<crate::io::vtk::PvdEntry>,
    state: RunState,
}

/// [`Saved`] borrowed, for writing (the same encoding).
#[derive(serde::Serialize)]
struct SavedRef<'a> {
    shapes: &'a [GrainShape],
    materials: &'a crate::engine::world::MaterialTable,
    pvd: &'a [crate::io::vtk::PvdEntry],
    state: RunStateRef<'a>,
}

/// Runs `cfg` into the prepared folder `dir`: VTK series of the shear stage (`series.pvd`,
/// `vtk/`), then `shear.csv`, the plots and the summaries. Returns the summary text. Checkpoints
/// as `cfg.run.checkpoint_every` says.
pub fn execute(
    cfg: &ShearConfig,
    base: &std::path::Path,
    dir: &std::path::Path,
    progress: Progress,
) -> Result<(String, Outcome), String> {
    let cfg = &cfg.with_grain_effects();
    let materials =
        crate::io::config::materials(&cfg.materials, base).map_err(|e| e.to_string())?;
    let shapes = grain_shapes(cfg, base)?;
    let cfg_text = format!("{cfg:#?}");
    let p = dir.join("run_config.txt");
    crate::io::atomic::write_atomic(&p, cfg_text.as_bytes())
        .map_err(|e| format!("{}: {e}", p.display()))?;
    crate::parallel::stepping(|| {
        execute_from(cfg, &shapes, &materials, dir, progress, Vec::new(), None)
    })
}

/// Continues the run in `dir` from its checkpoint, with the configuration stored there (its
/// checkpoint interval replaced by `checkpoint_every` if given). Returns the configuration too.
pub fn resume(
    dir: &std::path::Path,
    checkpoint_every: Option<u64>,
    progress: Progress,
) -> Result<(String, Outcome, ShearConfig), String> {
    let path = dir.join(CHECKPOINT);
    if !path.exists() {
        return Err(format!(
            "{}: no checkpoint to resume from (a run writes one when run.checkpoint_every or --checkpoint-every is not 0)",
            path.display()
        ));
    }
    let (header, saved): (_, Saved) =
        crate::io::checkpoint::read(&path, KIND).map_err(|e| e.to_string())?;
    let mut cfg: ShearConfig = serde_json::from_value(header.config).map_err(|e| {
        format!(
            "{}: the configuration in the header is not a valid run: {e}",
            path.display()
        )
    })?;
    // The effects are stored as written (`[effects]`); resolve them again, as reading does.
    cfg.resolve(crate::physics::effects::builtin())
        .map_err(|(field, m)| format!("{}: stored configuration: {field}: {m}", path.display()))?;
    config::validate(&cfg, &format!("{} (stored configuration)", path.display()))
        .map_err(|e| e.to_string())?;
    if let Some(n) = checkpoint_every {
        cfg.run.checkpoint_every = n;
    }
    let stale = crate::io::atomic::remove_stale_temps(dir)
        + crate::io::atomic::remove_stale_temps(&dir.join("vtk"));
    progress(
        &format!(
            "resuming from {} ({}; {stale} partial file(s) of the killed run removed)",
            path.display(),
            header.stage
        ),
        0.0,
    );
    let (text, outcome) = crate::parallel::stepping(|| {
        execute_from(
            &cfg,
            &saved.shapes,
            &saved.materials,
            dir,
            progress,
            saved.pvd,
            Some(saved.state),
        )
    })?;
    Ok((text, outcome, cfg))
}

fn execute_from(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
    dir: &std::path::Path,
    progress: Progress,
    pvd_entries: Vec<crate::io::vtk::PvdEntry>,
    resume: Option<RunState>,
) -> Result<(String, Outcome), String> {
    let pvd = std::cell::RefCell::new(crate::io::vtk::PvdSeries::new(&dir.join("series.pvd")));
    for e in &pvd_entries {
        pvd.borrow_mut().add(e.time, e.part, &e.name, &e.file);
    }
    let vtk_dir = dir.join("vtk");
    let mut frame = |w: &World, k: usize| -> Result<(), String> {
        let parts = crate::io::output::write_frame(w, &vtk_dir, k).map_err(|e| e.to_string())?;
        let mut pvd = pvd.borrow_mut();
        for (part, (name, file)) in parts.iter().enumerate() {
            pvd.add(w.time, part as u32, name, &format!("vtk/{file}"));
        }
        pvd.write().map_err(|e| e.to_string())
    };
    let ck_path = dir.join(CHECKPOINT);
    let mut save = |state: RunStateRef| -> Result<(), String> {
        let (step, stage, time) = state.describe(cfg);
        let pvd = pvd.borrow();
        let saved = SavedRef {
            shapes,
            materials,
            pvd: pvd.entries(),
            state,
        };
        crate::io::checkpoint::write(&ck_path, KIND, step, &stage, time, cfg, &saved)
            .map_err(|e| e.to_string())?;
        Ok(())
    };
    let ck = Checkpoints {
        every: cfg.run.checkpoint_every,
        save: &mut save,
    };
    let outcome = match run_resumable(cfg, shapes, materials, progress, &mut frame, ck, resume) {
        Ok(o) => o,
        Err(RunError::Failed(e)) => return Err(e),
        Err(RunError::BlowUp { message, rows }) => {
            // Keep what the run had measured: the rows so far, and the frames already written.
            let p = dir.join("shear.csv");
            crate::io::atomic::write_atomic(&p, report::csv_text(&rows).as_bytes())
                .map_err(|e| format!("{message}; and {}: {e}", p.display()))?;
            return Err(format!(
                "{message}; the {} rows of shear.csv and the VTK frames up to that step are kept in {}",
                rows.len(),
                dir.display()
            ));
        }
    };
    let text = report::write(dir, cfg, &outcome)?;
    // The run is complete and its outputs written: its checkpoint has served.
    if ck_path.exists() {
        std::fs::remove_file(&ck_path).map_err(|e| format!("{}: {e}", ck_path.display()))?;
    }
    Ok((text, outcome))
}

/// A run-time estimate of a test before it starts.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Estimate {
    pub grains: usize,
    pub fibres: usize,
    pub spheres: usize,
    pub dt: f64,
    pub dt_set_by: String,
    pub preparation_steps: u64,
    pub consolidation_steps: u64,
    pub shear_steps: u64,
    pub sphere_steps_per_second: f64,
    /// Rebuilds of the Verlet lists within the [`ESTIMATE_STEPS`] timed steps.
    pub timed_rebuilds: u64,
    /// Sphere-steps of the whole run at these step counts (the preparation's layers counted with
    /// the spheres in the box at the time).
    pub sphere_steps: f64,
    pub hours: f64,
    pub bytes_per_sphere: f64,
}

/// Steps timed by [`estimate`].
pub const ESTIMATE_STEPS: u64 = 300;

/// Estimates the cost of `cfg`: inserts the first layer (exact counts, scaled by the number of
/// layers), derives the time step and the step counts of the three stages (preparation and
/// consolidation: the caps of the run's loops, [`compaction_cap`] per layer and
/// [`consolidation_cap`]; shear: `γ_max·D/(v·dt)`), and times [`ESTIMATE_STEPS`] steps of the first
/// layer, after 20 that build its lists, to get the speed. That layer is a loose cloud with few
/// contacts: the consolidated paper grains of `sandrubber bench --scenario P` (the paper
/// specimen at a tenth of its volume) ran at 3.6e7 sphere-steps/s on 2 threads where the loose
/// layers of the same grains ran at 4.7–7.9e7, so read the wall time as a lower bound at these
/// step counts; the bench gives it at the dense specimen's speed.
pub fn estimate(
    cfg: &ShearConfig,
    shapes: &[GrainShape],
    materials: &crate::engine::world::MaterialTable,
) -> Result<Estimate, String> {
    let mut one = cfg.clone();
    one.specimen.layers = 1;
    one.box_.height = crate::units::Length(cfg.box_.height.0 / cfg.specimen.layers as f64);
    let (sand, rubber, wall) = material_indices(materials)?;
    // The laws and densities the run will use (effects, mass scaling).
    let (effect_materials, bond) = with_effects(cfg, materials, sand, wall);
    let materials = &effect_materials;
    let mut builder = specimen::Builder::new(&one, shapes, materials.density[rubber as usize]);
    let s = &cfg.specimen;
    let (dt_c, what) = timestep(
        cfg,
        shapes,
        materials,
        (sand, rubber, wall),
        builder.fibre_density,
        &bond,
    );
    let dt = cfg.run.dt_safety * dt_c;
    // The box, skin and plate of the run's first layer (see [`prepare_resumable`]).
    let d = cfg.box_.diameter.0;
    let (walls_v, walls, r_min) = run_box(cfg, shapes, wall);
    let mut world = specimen::empty_world(
        walls_v,
        materials.clone(),
        dt,
        cfg.run.damping,
        cfg.run.compaction_skin * r_min,
        bond,
    );
    let mut info = Vec::new();
    let (ng, nf, z_hi) = builder.add_layer(&mut world, &mut info, 0, 0.0, sand, rubber)?;
    set_plate_z(&mut world, &walls, z_hi + 1e-3 * r_min);
    // The first steps build the cell grid and the lists of the whole layer (a cost a run pays
    // once): left out of the timing, which then covers ESTIMATE_STEPS steps of the falling cloud.
    for _ in 0..20 {
        world.step();
    }
    let rebuilds_before = world.stats.rebuilds;
    let t = std::time::Instant::now();
    for _ in 0..ESTIMATE_STEPS {
        world.step();
    }
    let rate = world.state.spheres.len() as f64 * ESTIMATE_STEPS as f64
        / t.elapsed().as_secs_f64().max(1e-9);
    let timed_rebuilds = world.stats.rebuilds - rebuilds_before;
    let layers = s.layers as u64;
    let h_layer = one.box_.height.0;
    let travel = (z_hi - h_layer).max(0.0);
    // The caps of the run's own loops: the paper preset's first layer under mass scaling 100
    // took 102,000 consolidation steps against a cap of 341,880, and a compaction of about its
    // cap (1,415 s on 2 threads at the ~1.2e7 sphere-steps/s its consolidation ran at).
    let per_layer = compaction_cap(travel, cfg.loading.compaction_velocity.0, dt);
    let preparation_steps = layers * per_layer;
    let consolidation_steps = consolidation_cap(cfg.run.mass_scaling, dt);
    let shear_steps = (cfg.loading.max_shear_strain * d / cfg.loading.shear_velocity.0 / dt) as u64;
    let spheres = world.state.spheres.len() * layers as usize;
    // Layer k of L is compacted with k/L of the spheres in the box.
    let preparation = per_layer as f64 * spheres as f64 * (layers + 1) as f64 / 2.0;
    let total = preparation + (consolidation_steps + shear_steps) as f64 * spheres as f64;
    // Memory: the per-sphere and per-body arrays plus the contact lists of the loose layer.
    let bytes = (world.state.spheres.len() * (3 * 24 + 24 + 8 + 4 + 2 + 24 + 24)
        + world.state.bodies.len() * 400
        + world.contacts.len() * (8 + std::mem::size_of::<crate::physics::contact::History>() + 96))
        as f64
        / world.state.spheres.len().max(1) as f64;
    Ok(Estimate {
        grains: ng * layers as usize,
        fibres: nf * layers as usize,
        spheres,
        dt,
        dt_set_by: what,
        preparation_steps,
        consolidation_steps,
        shear_steps,
        sphere_steps_per_second: rate,
        timed_rebuilds,
        sphere_steps: total,
        hours: total / rate / 3600.0,
        bytes_per_sphere: bytes,
    })
}
