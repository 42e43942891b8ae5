//! Many-body runs: a deposited packing carries its weight; results do not depend on threads, nor
//! on the near lists (the kernels visiting only the pairs near contact, or every candidate), the
//! skins, or the spheres' orientation being carried (it acts on nothing).

use nalgebra::UnitQuaternion;
use sandrubber::engine::world::World;
use sandrubber::engine::Vec3;
use sandrubber::io::config;
use std::path::Path;

mod common;
use common::box_walls;

/// Grains with μ = 0.5 between them and frictionless walls (so the side walls carry no weight).
fn scenario(bodies: &str, side: f64, height: f64, steps: u64) -> String {
    // Damping 0.3, kn = 1e3 N/m, dt = 8e-6 s (0.27 of √(m/k)). Local damping also damps gravity
    // (as in YADE and PFC) and, being proportional to |F|, lets a loose packing creep at constant
    // speed: at 0.7 the bottom force is still 1.3 % short after 1.1 s (measured), at 0.3 it is
    // within 1e-5 after 0.5 s. The softer spring only sets the step; the settling time is set by
    // gravity.
    format!(
        r#"
materials = "none"
[simulation]
steps = {steps}
dt = 8e-6
damping = 0.3
seed = 5
[[material]]
name = "g"
density = 2650
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "g"]
normal = {{ model = "linear_fixed", kn = 1e3 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
[[pair]]
materials = ["g", "w"]
normal = {{ model = "linear_fixed", kn = 1e3 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.0 }}
{walls}
{bodies}
"#,
        walls = box_walls("w", side, height)
    )
}

fn spheres(count: usize, side: f64, height: f64) -> String {
    format!(
        r#"[[generate]]
kind = "random_spheres"
count = {count}
radius_min = 0.45e-3
radius_max = 0.55e-3
material = "g"
region = {{ min = [0, 0, 0], max = [{side}, {side}, {height}] }}"#
    )
}

fn load(text: &str) -> (World, u64) {
    let l = config::from_str(text, "test.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    (l.world, l.steps)
}

#[test]
fn deposited_packing_rests_on_the_bottom_wall() {
    let (side, height) = (10e-3, 50e-3);
    let (mut w, steps) = load(&scenario(
        &spheres(2000, side, height),
        side,
        height,
        150_000,
    ));
    for v in w.state.bodies.vel.iter_mut() {
        *v = Vec3::new(0.0, 0.0, -0.5);
    }
    w.state.update_all_members();
    let weight: f64 = w.state.bodies.mass.iter().sum::<f64>() * 9.81;
    // Run until the bottom force has stayed within 1e-4 of the weight for three checks in a row
    // (or the step budget is used up; the assertion below then fails).
    // On a pool thread (see `parallel::on_worker`).
    sandrubber::parallel::on_worker(|| {
        let mut calm = 0;
        for k in 0..steps {
            w.step();
            if k % 5000 == 4999 {
                if (-w.walls[0].force.z / weight - 1.0).abs() < 1e-4 {
                    calm += 1;
                } else {
                    calm = 0;
                }
                if calm == 3 {
                    break;
                }
            }
        }
    });
    w.compute_forces();
    let bottom = -w.walls[0].force.z;
    let ke = w.kinetic_energy_now();
    eprintln!(
        "bottom wall {bottom:.6e} N, weight {weight:.6e} N, ratio − 1 = {:.2e}, kinetic energy {ke:.2e} J, coordination {:.2}",
        bottom / weight - 1.0,
        w.coordination()
    );
    // At rest the frictionless side walls carry nothing vertical, so the bottom carries the
    // weight; what is left is the residual motion damped out at rate ~0.7 per cycle. 0.1 % is
    // the issue's bound.
    assert!(
        (bottom / weight - 1.0).abs() < 1e-3,
        "bottom {bottom} vs weight {weight}"
    );
    // At rest: the kinetic energy is a negligible fraction of the potential energy of one radius
    // of drop of the whole packing (residual rattling, measured ~3e-10 J against 1.4e-5 J).
    assert!(
        ke < 1e-3 * weight * 0.5e-3,
        "not at rest: kinetic energy {ke} J"
    );
}

/// How the kernels pick the pairs they visit.
#[derive(Clone, Copy)]
enum Near {
    /// Every pair of the Verlet lists.
    Off,
    /// Near lists of this fraction of the skin, kept even where they do not pay.
    Always(f64),
    /// The engine's default: near lists where they pay.
    Default,
    /// The width changed by hand every 1,000 steps (0.05, 0.2, 1, 0.05, …; always kept).
    Switching,
    /// Default near lists, and the Verlet skin changed by hand every 1,000 steps (× 0.25, 3
    /// and 1 of the file's, as a shear run narrows it after compaction and a resumed run may
    /// widen it): no result depends on the skin.
    Skins,
    /// Default near lists, and spherical bodies without the turn of their orientation
    /// (`World::sphere_orientation` off): nothing else may change.
    NoSphereTurn,
    /// Default near lists, the hot loops' copies for any processor instead of the AVX ones
    /// (`engine::wide`; the same copies as `Default` on a processor without AVX).
    Baseline,
}

/// Near lists of the engine's default width, always used.
const NEAR: Near = Near::Always(sandrubber::engine::world::NEAR_FRACTION);

/// Runs the scenario on `threads` threads with the near lists `near`.
fn run_on(threads: usize, near: Near, text: &str) -> World {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .unwrap();
    let (mut w, steps) = load(text);
    match near {
        Near::Off => w.near_fraction = 1.0,
        Near::Always(f) => {
            w.near_fraction = f;
            w.near_payback = 0.0;
        }
        Near::Default => {}
        Near::Switching => w.near_payback = 0.0,
        Near::Skins => {}
        Near::NoSphereTurn => w.sphere_orientation = false,
        Near::Baseline => {}
    }
    let skin = w.params.skin;
    for v in w.state.bodies.vel.iter_mut() {
        *v = Vec3::new(0.0, 0.0, -0.5);
    }
    w.state.update_all_members();
    let mut steps_all = || {
        for k in 0..steps {
            if matches!(near, Near::Switching) && k % 1000 == 0 {
                w.near_fraction = [0.05, 0.2, 1.0][(k / 1000 % 3) as usize];
            }
            if matches!(near, Near::Skins) && k % 1000 == 0 {
                w.set_skin(skin * [0.25, 3.0, 1.0][(k / 1000 % 3) as usize]);
            }
            w.compute_forces();
            // The sums the kernels make (one block of spheres per thread, the contributions to
            // the spheres on a block's edge kept by the blocks and added after the kernels) are
            // a gather of every sphere in list order, bit for bit.
            if k % 5000 == 0 || k + 1 == steps {
                assert!(
                    w.sums_agree(),
                    "sums differ from the gather at step {k} on {threads} threads"
                );
            }
            w.integrate();
        }
    };
    pool.install(move || {
        if matches!(near, Near::Baseline) {
            sandrubber::engine::wide::baseline(steps_all)
        } else {
            steps_all()
        }
    });
    if threads > 1 {
        let (edge, n) = w.boundary_spheres();
        eprintln!("{threads} threads: {edge} of {n} spheres' sums added from the blocks' spills");
        // Small lists get one block (no thread handed a few pairs); these runs must end with
        // several, or the comparison with one thread would prove nothing.
        assert!(
            edge > 0,
            "{threads} threads: one block of spheres at the end"
        );
        // Blocks planned again when the kernels' work drifted from the plan, not only at the
        // near builds (each plans once): the sums must not depend on where the blocks are cut.
        // (Near lists narrower than the skin are built so often that most plans come with
        // them; with the Verlet lists alone the near builds are the list rebuilds.)
        assert!(
            !matches!(near, Near::Off) || w.stats.block_plans > w.stats.near_builds,
            "{threads} threads: blocks never planned again for drift ({} plans, {} near builds)",
            w.stats.block_plans,
            w.stats.near_builds
        );
    }
    eprintln!(
        "{threads} threads, near lists {} of the skin: {} near builds, {} list rebuilds, {} plans of the blocks; {} of {} sphere pairs in the near list at the end",
        w.near_fraction,
        w.stats.near_builds,
        w.stats.rebuilds,
        w.stats.block_plans,
        w.contacts.near_len(),
        w.contacts.len()
    );
    w
}

/// The near lists did their work in `w`: built more often than the Verlet lists, and holding
/// fewer pairs (else comparing with `Near::Off` proves nothing).
fn assert_near_lists_used(w: &World) {
    assert!(
        w.stats.near_builds > 2 * w.stats.rebuilds && w.contacts.near_len() < w.contacts.len(),
        "near lists not exercised: {} near builds, {} rebuilds, {} of {} pairs",
        w.stats.near_builds,
        w.stats.rebuilds,
        w.contacts.near_len(),
        w.contacts.len()
    );
}

fn assert_identical(a: &World, b: &World) {
    assert_eq!(a.state.spheres.pos.len(), b.state.spheres.pos.len());
    for (k, (p, q)) in a
        .state
        .spheres
        .pos
        .iter()
        .zip(&b.state.spheres.pos)
        .enumerate()
    {
        for c in 0..3 {
            assert_eq!(
                p[c].to_bits(),
                q[c].to_bits(),
                "sphere {k} differs: {p:?} vs {q:?}"
            );
        }
    }
    for (p, q) in a.state.bodies.omega.iter().zip(&b.state.bodies.omega) {
        assert_eq!(p.map(f64::to_bits), q.map(f64::to_bits));
    }
    assert_eq!(a.bonds.state.len(), b.bonds.state.len());
    for (p, q) in a.bonds.state.iter().zip(&b.bonds.state) {
        assert_eq!(p.f_n.to_bits(), q.f_n.to_bits(), "bond forces differ");
    }
}

#[test]
fn one_two_and_three_threads_give_bit_identical_spheres() {
    // Also with and without near lists: the 2-thread run visits every pair of the Verlet lists.
    let (side, height) = (10e-3, 50e-3);
    let text = scenario(&spheres(2000, side, height), side, height, 25_000);
    let a = run_on(1, NEAR, &text);
    let b = run_on(2, Near::Off, &text);
    assert!(
        a.contact_count() > 1000,
        "the run must have many contacts to mean anything"
    );
    assert_near_lists_used(&a);
    assert_identical(&a, &b);
    // Three blocks of spheres: a block that is neither first nor last; narrower near lists.
    assert_identical(&a, &run_on(3, Near::Always(0.05), &text));
    // The kernels, the integration and the placing compiled for any processor give the AVX
    // copies' bits (on a processor without AVX both runs take the same copies).
    assert_identical(&a, &run_on(2, Near::Baseline, &text));
}

#[test]
fn one_and_two_threads_give_bit_identical_clumps() {
    let (side, height) = (10e-3, 50e-3);
    let clumps = r#"[[generate]]
kind = "random_clumps"
count = 250
template = [[0, 0, 0, 0.5e-3], [0.6e-3, 0, 0, 0.4e-3], [0, 0.5e-3, 0.2e-3, 0.35e-3]]
material = "g"
region = { min = [0, 0, 0], max = [10e-3, 10e-3, 48e-3] }"#;
    let text = scenario(clumps, side, height, 25_000);
    let a = run_on(1, NEAR, &text);
    let b = run_on(2, Near::Off, &text);
    assert!(
        a.contact_count() > 200,
        "the run must have contacts to mean anything"
    );
    assert_near_lists_used(&a);
    assert_identical(&a, &b);
    // Near lists made narrower and wider by hand mid-run.
    assert_identical(&a, &run_on(2, Near::Switching, &text));
    // The Verlet skin made narrower and wider mid-run: the lists are rebuilt at other steps
    // and hold other candidates (a widened skin whose lists were not rebuilt at once would
    // let pairs approach unseen, and this comparison fail).
    let c = run_on(1, Near::Skins, &text);
    assert!(
        c.stats.rebuilds != a.stats.rebuilds,
        "the skins changed nothing in the rebuilds ({})",
        a.stats.rebuilds
    );
    assert_identical(&a, &c);
    // The loops compiled for any processor, as in the test of spheres.
    assert_identical(&a, &run_on(1, Near::Baseline, &text));
}

#[test]
fn one_two_and_three_threads_give_bit_identical_fibres() {
    // 200 seven-sphere bonded fibres (4 × 1 mm) on a lattice, alternately along x and y, dropped
    // into the box: they land, bend, slide over each other and pile up.
    let (side, height) = (10e-3, 50e-3);
    let mut fibres = String::new();
    for layer in 0..20 {
        for a in 0..2 {
            for b in 0..5 {
                let (u, v) = (2.5e-3 + 5e-3 * a as f64, 1e-3 + 2e-3 * b as f64);
                let (x, y, dir) = if layer % 2 == 0 {
                    (u, v, "[1, 0, 0]")
                } else {
                    (v, u, "[0, 1, 0]")
                };
                let z = 2e-3 + 1.5e-3 * layer as f64;
                fibres.push_str(&format!(
                    "[[fibre]]\nmaterial = \"g\"\ncentre = [{x:e}, {y:e}, {z:e}]\ndirection = {dir}\nlength = 4e-3\nwidth = 1e-3\n"
                ));
            }
        }
    }
    let text = scenario(&fibres, side, height, 15_000);
    let a = run_on(1, NEAR, &text);
    let b = run_on(2, Near::Off, &text);
    assert_eq!(a.fibres.len(), 200);
    assert!(
        a.contact_count() > 300,
        "the run must have contacts to mean anything: {}",
        a.contact_count()
    );
    assert_near_lists_used(&a);
    assert_identical(&a, &b);
    assert_identical(&a, &run_on(3, Near::Default, &text));
    // The loops compiled for any processor, as in the test of spheres.
    assert_identical(&a, &run_on(2, Near::Baseline, &text));
    // Fibre spheres are spherical bodies: without their orientation's turn, the bonds, the
    // contacts and every motion are the same bit for bit, and the orientations stay at the
    // start's (the identity). The first run's fibres spun, or this would prove nothing.
    let c = run_on(2, Near::NoSphereTurn, &text);
    assert_identical(&a, &c);
    let identity = UnitQuaternion::identity();
    let turned = a
        .state
        .bodies
        .ori
        .iter()
        .filter(|&&q| q != identity)
        .count();
    assert!(
        turned > 1000,
        "only {turned} fibre spheres turned in the first run"
    );
    assert!(
        c.state.bodies.ori.iter().all(|&q| q == identity),
        "a sphere turned with its orientation switched off"
    );
}
