//! `sandrubber bench`: scenario A of the engine-core issue — 20,000 spheres of radius 0.5 mm,
//! density 2650 kg/m³, kn = 1e4 N/m, ks = kn/1.5, μ = 0.5, dt = 1e-6 s, gravity, a box of plane
//! walls, a settled packing, Verlet search distance 0.5 mm — timed over 2,000 steps on each
//! requested thread count, plus the bare contact-force kernel over the same prebuilt list.

use crate::engine::clump::{self, InertiaRule};
use crate::engine::state::{BodySpec, State};
use crate::engine::wall::{Wall, WallMotion, WallShape};
use crate::engine::world::{MaterialTable, Params, World};
use crate::engine::Vec3;
use crate::physics::contact::{Normal, PairLaw, Tangential};
use rand::{Rng, SeedableRng};
use std::fmt::Write;
use std::time::Instant;

const R: f64 = 0.5e-3;

/// Builds the packing: spheres on a loose cubic lattice with jitter, in a box, then settled.
pub fn settled_packing(n: usize, log: &mut dyn FnMut(String)) -> World {
    let law = PairLaw {
        normal: Normal::LinearFixed { kn: 1e4 },
        tangential: Tangential::Coulomb {
            kappa: 1.5,
            mu: 0.5,
        },
        rolling: None,
        damping: None,
        cohesion: None,
    };
    let materials = MaterialTable {
        names: vec!["grain".into()],
        density: vec![2650.0],
        laws: vec![Some(law)],
    };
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
        let spec = BodySpec {
            spheres: vec![(c, R)],
            material: 0,
            velocity: Vec3::zeros(),
            omega: Vec3::zeros(),
            blocked: 0,
        };
        let p = clump::mass_properties(&spec.spheres, 2650.0, InertiaRule::default());
        state.add_body(&spec, &p);
    }
    let plane = |name: &str, point: Vec3, normal: Vec3| {
        Wall::new(
            name,
            WallShape::Plane { point, normal },
            WallMotion::Fixed,
            0,
        )
    };
    let h = 40.0 * spacing;
    let walls = vec![
        plane("bottom", Vec3::zeros(), Vec3::z()),
        plane("x0", Vec3::zeros(), Vec3::x()),
        plane("x1", Vec3::new(width, 0.0, 0.0), -Vec3::x()),
        plane("y0", Vec3::zeros(), Vec3::y()),
        plane("y1", Vec3::new(0.0, width, 0.0), -Vec3::y()),
        plane("top", Vec3::new(0.0, 0.0, h), -Vec3::z()),
    ];
    let params = Params {
        dt: 1e-6,
        gravity: Vec3::new(0.0, 0.0, -9.81),
        damping: 0.7,
        skin: 0.5e-3,
        rotation: Default::default(),
    };
    let mut w = World::new(state, walls, materials, params);
    // Settle with a larger step (still 0.25 of the critical √(m/k) = 1.18e-5 s) and damping.
    w.params.dt = 3e-6;
    let t0 = Instant::now();
    let mut k = 0;
    loop {
        w.step();
        k += 1;
        if k % 2000 == 0 {
            let ke = w.kinetic_energy();
            let weight: f64 = w.state.bodies.mass.iter().sum::<f64>() * 9.81;
            let ratio = w.walls[0].force.z.abs() / weight;
            if k >= 6000 && (ratio - 1.0).abs() < 0.02 && ke < 1e-9 * weight * R {
                break;
            }
            if k >= 40_000 {
                break;
            }
        }
    }
    log(format!(
        "settled {n} spheres in {k} steps ({:.1} s); bottom wall carries {:.4} of the weight",
        t0.elapsed().as_secs_f64(),
        w.walls[0].force.z.abs() / (w.state.bodies.mass.iter().sum::<f64>() * 9.81)
    ));
    w.params.dt = 1e-6;
    w
}

/// Runs the benchmark and returns the report table.
pub fn run(
    n: usize,
    steps: u64,
    threads: &[usize],
    log: &mut dyn FnMut(String),
) -> anyhow::Result<String> {
    if n < 10 || steps == 0 || threads.is_empty() || threads.contains(&0) {
        anyhow::bail!("bench needs --spheres ≥ 10, --steps ≥ 1 and thread counts ≥ 1");
    }
    let base = settled_packing(n, log);
    let mut rep = String::new();
    let pairs = base.contacts.len() as f64 / n as f64;
    let mut probe = base.clone();
    probe.compute_forces();
    let z = probe.coordination();
    writeln!(
        rep,
        "scenario A: {n} spheres, r = 0.5 mm, kn = 1e4 N/m, dt = 1e-6 s, {steps} timed steps"
    )
    .ok();
    writeln!(
        rep,
        "candidate pairs per sphere {pairs:.2} (search distance 0.5 mm), coordination {z:.2}"
    )
    .ok();
    writeln!(
        rep,
        "{:<28} {:>7} {:>16} {:>12}",
        "what", "threads", "sphere-steps/s", "ratio"
    )
    .ok();
    let mut first = None;
    for &t in threads {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(t).build()?;
        let mut w = base.clone();
        let (full, kern) = pool.install(|| {
            for _ in 0..20 {
                w.step();
            }
            let t0 = Instant::now();
            for _ in 0..steps {
                w.step();
            }
            let full = t0.elapsed().as_secs_f64();
            let t1 = Instant::now();
            for _ in 0..steps {
                w.contact_kernel_only();
            }
            (full, t1.elapsed().as_secs_f64())
        });
        let rate = n as f64 * steps as f64 / full;
        let krate = n as f64 * steps as f64 / kern;
        let f = *first.get_or_insert(rate);
        writeln!(
            rep,
            "{:<28} {:>7} {:>16.3e} {:>12.2}",
            "full step",
            t,
            rate,
            rate / f
        )
        .ok();
        writeln!(
            rep,
            "{:<28} {:>7} {:>16.3e} {:>12.2}",
            "contact kernel (floor)",
            t,
            krate,
            krate / f
        )
        .ok();
        writeln!(
            rep,
            "{:<28} {:>7} {:>16} {:>12.2}",
            "full step / kernel time",
            t,
            "",
            full / kern
        )
        .ok();
    }
    writeln!(
        rep,
        "for scale (issue figures, not measured here): LIGGGHTS 3.8.0 ≈ 5.9e6 on 1 process, YADE 2023.02a ≈ 6.6e5 on 1 thread"
    )
    .ok();
    Ok(rep)
}
