//! Sliding test (paper §3.3, Fig. 13): a particle rests on a rubber block on a slope fixed at the
//! measured angle θ; the particle–block friction μ is lowered from 1.0 until the particle moves.
//! The critical μ is the lowest value that keeps it static, found by bisection.
//!
//! Procedure per trial μ: the particle is placed touching the block (a plane) and settled under
//! gravity normal to the block with μ = 1 and damping 0.7; then gravity is tilted by θ (the slope)
//! and μ set to the trial value (for the contacts already formed too). Movement criterion: the
//! particle's centre moves down the slope by more than 1 % of its smallest sphere's diameter
//! during the second half of a `watch`-second window (the first half lets a grain rock onto its
//! final contacts), with the model's local damping 0.7 on (undamped, the sudden tilt makes a chain
//! of contacts ring and creep by repeated slips, which is not sliding). An elastic shear spring
//! alone moves it by `m·g·sinθ/ks`, ~1e-8 m here, far below that. A uniform slip, whose
//! acceleration damping scales by 0.3, is missed only if `μ > tanθ − δ` with
//! `δ = 0.01·d_min/(0.375·0.3·g·cosθ·watch²)`, 2.4e-4 for 1 mm spheres at 20° and the default
//! 0.2 s.

use crate::engine::clump::{self, InertiaRule};
use crate::engine::state::{dof, BodySpec, State};
use crate::engine::wall::{Wall, WallMotion, WallShape};
use crate::engine::world::{MaterialTable, Params, World};
use crate::engine::Vec3;
use crate::physics::contact::{Normal, PairLaw, StiffnessRule, Tangential};
use rand::{Rng, SeedableRng};

/// The particle put on the slope.
#[derive(Debug, Clone)]
pub enum Particle {
    /// A sphere whose rotation is blocked (a sliding block): static exactly while μ ≥ tanθ.
    BlockedSphere { radius: f64 },
    /// A rigid clump of spheres `(centre, radius)` (a sand grain).
    Clump(Vec<(Vec3, f64)>),
    /// A 1 × 1 × 4 mm rubber fibre of 7 bonded spheres lying along the slope's fall line
    /// (Table 1 bond law).
    Fibre,
}

/// Settings.
#[derive(Debug, Clone)]
pub struct Options {
    pub angle_deg: f64,
    /// Bisection stops when the bracket on μ is narrower than this.
    pub tolerance: f64,
    pub settle: f64,
    pub watch: f64,
    /// Particle–block contact: E* (Pa) and κ (Table 1 sand–rubber: 2.19 MPa, 1.46).
    pub e_star: f64,
    pub kappa: f64,
    pub density: f64,
}

impl Default for Options {
    fn default() -> Self {
        Options {
            angle_deg: 27.5,
            tolerance: 0.005,
            settle: 0.05,
            watch: 0.2,
            e_star: 2.19e6,
            kappa: 1.46,
            density: 2650.0,
        }
    }
}

fn law(o: &Options, mu: f64) -> PairLaw {
    PairLaw {
        normal: Normal::Linear {
            e_star: o.e_star,
            rule: StiffnessRule::Pfc,
        },
        tangential: Tangential::Coulomb { kappa: o.kappa, mu },
        rolling: None,
        damping: None,
        cohesion: None,
    }
}

fn build(o: &Options, p: &Particle) -> (World, f64) {
    if let Particle::Fibre = p {
        return build_fibre(o);
    }
    let (spheres, blocked) = match p {
        Particle::Fibre => unreachable!("handled above"),
        Particle::BlockedSphere { radius } => (
            vec![(Vec3::new(0.0, 0.0, *radius), *radius)],
            dof::RX | dof::RY | dof::RZ,
        ),
        Particle::Clump(s) => {
            let low = s.iter().map(|(c, r)| c.z - r).fold(f64::INFINITY, f64::min);
            (
                s.iter()
                    .map(|(c, r)| (c - Vec3::new(0.0, 0.0, low), *r))
                    .collect(),
                0,
            )
        }
    };
    let size = spheres
        .iter()
        .map(|(c, r)| c.norm() + r)
        .fold(0.0, f64::max);
    let spec = BodySpec {
        spheres,
        material: 0,
        velocity: Vec3::zeros(),
        omega: Vec3::zeros(),
        blocked,
    };
    let mut state = State::default();
    let props = clump::mass_properties(&spec.spheres, o.density, InertiaRule::default());
    state.add_body(&spec, &props);
    let materials = MaterialTable {
        names: vec!["particle".into(), "block".into()],
        density: vec![o.density, 1100.0],
        laws: vec![Some(law(o, 1.0)); 4],
    };
    let wall = Wall::new(
        "block",
        WallShape::Plane {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        },
        WallMotion::Fixed,
        1,
    );
    let rmin = state
        .spheres
        .radius
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    let m = o.density * 4.0 / 3.0 * std::f64::consts::PI * rmin.powi(3);
    let k = law(o, 1.0).birth(rmin, None).kn;
    let params = Params {
        dt: 0.2 * (m / k).sqrt(),
        gravity: Vec3::new(0.0, 0.0, -9.81),
        damping: 0.7,
        skin: 0.2 * rmin,
        rotation: Default::default(),
    };
    (World::new(state, vec![wall], materials, params), size)
}

fn build_fibre(o: &Options) -> (World, f64) {
    let mut state = State::default();
    let r = 0.5e-3;
    for k in 0..7 {
        let spec = BodySpec {
            spheres: vec![(Vec3::new(-1.5e-3 + 0.5e-3 * k as f64, 0.0, r), r)],
            material: 0,
            velocity: Vec3::zeros(),
            omega: Vec3::zeros(),
            blocked: 0,
        };
        let props = clump::mass_properties(&spec.spheres, o.density, InertiaRule::default());
        state.add_body(&spec, &props);
    }
    let rubber = PairLaw {
        normal: Normal::Linear {
            e_star: 1.1e6,
            rule: StiffnessRule::Pfc,
        },
        tangential: Tangential::Coulomb {
            kappa: 1.461,
            mu: 0.71,
        },
        rolling: None,
        damping: None,
        cohesion: None,
    };
    let materials = MaterialTable {
        names: vec!["particle".into(), "block".into()],
        density: vec![o.density, 1100.0],
        laws: vec![
            Some(rubber),
            Some(law(o, 1.0)),
            Some(law(o, 1.0)),
            Some(law(o, 1.0)),
        ],
    };
    let wall = Wall::new(
        "block",
        WallShape::Plane {
            point: Vec3::zeros(),
            normal: Vec3::z(),
        },
        WallMotion::Fixed,
        1,
    );
    let m = o.density * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3);
    let k = law(o, 1.0)
        .birth(r, None)
        .kn
        .max(9e8 * std::f64::consts::PI * r * r);
    let params = Params {
        dt: 0.2 * (m / k).sqrt(),
        gravity: Vec3::new(0.0, 0.0, -9.81),
        damping: 0.7,
        skin: 0.2 * r,
        rotation: Default::default(),
    };
    let mut w = World::new(state, vec![wall], materials, params);
    w.add_fibre(0, 7);
    (w, 2.0 * r)
}

/// True when the particle stays put on the slope with friction `mu`.
pub fn is_static(o: &Options, p: &Particle, mu: f64) -> bool {
    trial(o, p, mu).0
}

/// One trial: whether the particle stayed put, and the world at the end of the trial (or at the
/// moment it was seen moving).
pub fn trial(o: &Options, p: &Particle, mu: f64) -> (bool, World) {
    let (mut w, size) = build(o, p);
    let dt = w.params.dt;
    for _ in 0..(o.settle / dt) as usize {
        w.step();
    }
    let th = o.angle_deg.to_radians();
    w.params.gravity = Vec3::new(9.81 * th.sin(), 0.0, -9.81 * th.cos());
    let pp = w.materials.laws[0];
    // The contacts already touching the slope take the new μ with the law.
    w.materials.laws = vec![pp, Some(law(o, mu)), Some(law(o, mu)), Some(law(o, mu))];
    // A grain may first rock onto new contacts under the tilted gravity and then stop: only the
    // motion during the second half of the watch window counts.
    let n = (o.watch / dt) as usize;
    for _ in 0..n / 2 {
        w.step();
    }
    let x0 = w.state.bodies.pos[0];
    for _ in n / 2..n {
        w.step();
        if (w.state.bodies.pos[0].x - x0.x) > 0.01 * size {
            return (false, w);
        }
    }
    (true, w)
}

/// Lowest μ in [0, 1] that keeps the particle static (bisection); `None` if it moves at μ = 1.
pub fn critical_mu(o: &Options, p: &Particle) -> Option<f64> {
    if !is_static(o, p, 1.0) {
        return None;
    }
    let (mut lo, mut hi) = (0.0, 1.0);
    while hi - lo > o.tolerance {
        let mid = 0.5 * (lo + hi);
        if is_static(o, p, mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

/// Irregular grain shapes for the sliding test when no bubble-packed templates are at hand:
/// 6–10 spheres of radius 0.2–0.3 mm with centres uniform in a flattened ellipsoid of
/// semi-axes (0.8, 0.6, 0.15) mm (flat grains rest on several contacts), each shape at a random
/// orientation about the vertical. Seeded.
pub fn random_grains(n: usize, seed: u64) -> Vec<Vec<(Vec3, f64)>> {
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    (0..n)
        .map(|_| {
            let count = rng.gen_range(6..=10);
            let mut s = Vec::with_capacity(count);
            while s.len() < count {
                let u = Vec3::new(
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                    rng.gen_range(-1.0..1.0),
                );
                if u.norm() > 1.0 {
                    continue;
                }
                let c = Vec3::new(u.x * 0.8e-3, u.y * 0.6e-3, u.z * 0.15e-3);
                s.push((c, rng.gen_range(0.2e-3..0.3e-3)));
            }
            let q = nalgebra::UnitQuaternion::from_euler_angles(
                0.0,
                0.0,
                rng.gen_range(0.0..std::f64::consts::TAU),
            );
            s.into_iter()
                .map(|(c, r)| (q.transform_vector(&c), r))
                .collect()
        })
        .collect()
}

/// Runs the test over `shapes` random grains (and the blocked-sphere check), writes
/// `sliding.csv`, `sliding.png` and `summary.txt` into `dir`, returns the summary.
pub fn run(
    o: &Options,
    shapes: usize,
    seed: u64,
    dir: &std::path::Path,
) -> Result<String, crate::io::output::OutputError> {
    use std::fmt::Write as _;
    let mut csv = String::from("particle,spheres,critical_mu\n");
    let sphere = critical_mu(o, &Particle::BlockedSphere { radius: 0.5e-3 });
    writeln!(
        csv,
        "blocked_sphere,1,{}",
        sphere
            .map(|m| format!("{m}"))
            .unwrap_or("moves_at_1".into())
    )
    .ok();
    let fibre = critical_mu(
        &Options {
            e_star: 1.1e6,
            kappa: 1.461,
            density: 1700.0,
            ..o.clone()
        },
        &Particle::Fibre,
    );
    writeln!(
        csv,
        "rubber_fibre,7,{}",
        fibre.map(|m| format!("{m}")).unwrap_or("moves_at_1".into())
    )
    .ok();
    let mut mus = Vec::new();
    let mut rolled = 0;
    for (k, g) in random_grains(shapes, seed).into_iter().enumerate() {
        let n = g.len();
        match critical_mu(o, &Particle::Clump(g)) {
            Some(m) => {
                writeln!(csv, "grain_{k},{n},{m}").ok();
                mus.push(m);
            }
            None => {
                writeln!(csv, "grain_{k},{n},moves_at_1").ok();
                rolled += 1;
            }
        }
    }
    crate::io::atomic::write_atomic(&dir.join("sliding.csv"), csv.as_bytes())?;
    // VTK: the block sphere and the fibre at the end of a trial at their critical μ (resting on
    // the slope), one frame each, so they can be inspected in ParaView (the .pvd time is the
    // frame index here: 0 the block, 1 the fibre; they are separate trials).
    let mut pvd = crate::io::vtk::PvdSeries::new(&dir.join("series.pvd"));
    let fibre_opts = Options {
        e_star: 1.1e6,
        kappa: 1.461,
        density: 1700.0,
        ..o.clone()
    };
    for (k, (opts, part, mu)) in [
        (o, Particle::BlockedSphere { radius: 0.5e-3 }, sphere),
        (&fibre_opts, Particle::Fibre, fibre),
    ]
    .into_iter()
    .enumerate()
    {
        if let Some(mu) = mu {
            let (_, mut w) = trial(opts, &part, mu);
            w.compute_forces();
            for (no, (name, file)) in crate::io::output::write_frame(&w, &dir.join("vtk"), k)?
                .iter()
                .enumerate()
            {
                pvd.add(k as f64, no as u32, name, &format!("vtk/{file}"));
            }
        }
    }
    pvd.write()?;
    let n = mus.len() as f64;
    let mean = mus.iter().sum::<f64>() / n;
    let sd = (mus.iter().map(|m| (m - mean).powi(2)).sum::<f64>() / (n - 1.0).max(1.0)).sqrt();
    let series = vec![
        crate::io::plot::Series {
            label: "critical μ per grain".into(),
            x: (0..mus.len()).map(|k| k as f64).collect(),
            y: mus.clone(),
        },
        crate::io::plot::Series {
            label: format!("tan θ = {:.3}", o.angle_deg.to_radians().tan()),
            x: vec![0.0, mus.len().max(1) as f64 - 1.0],
            y: vec![o.angle_deg.to_radians().tan(); 2],
        },
    ];
    crate::io::plot::write_line_plot(
        &dir.join("sliding.png"),
        &crate::io::plot::LinePlot {
            title: &format!("Sliding test on a rubber block at {}°", o.angle_deg),
            x_label: "grain",
            y_label: "lowest static friction coefficient",
            series: &series,
        },
    )
    .map_err(|e| crate::io::output::OutputError::Write {
        path: dir.join("sliding.png"),
        source: std::io::Error::other(e.to_string()),
    })?;
    let mut t = String::new();
    writeln!(
        t,
        "slope {}°, tan θ = {:.4}, bisection tolerance {}",
        o.angle_deg,
        o.angle_deg.to_radians().tan(),
        o.tolerance
    )
    .ok();
    writeln!(
        t,
        "blocked sphere (sliding block): critical μ = {}",
        sphere
            .map(|m| format!("{m:.4}"))
            .unwrap_or("moves at μ = 1".into())
    )
    .ok();
    writeln!(t, "{} grains: critical μ mean {mean:.4}, standard deviation {sd:.4}; {rolled} rolled or tipped even at μ = 1", mus.len()).ok();
    crate::io::atomic::write_atomic(&dir.join("summary.txt"), t.as_bytes())?;
    Ok(t)
}
