//! Engine physics against analytic answers. Each tolerance says where its size comes from.

use sandrubber::engine::clump;
use sandrubber::engine::world::World;
use sandrubber::engine::Vec3;
use sandrubber::io::config;
use std::path::Path;

mod common;
use common::box_walls;

fn world(toml: &str) -> (World, u64) {
    let l = config::from_str(toml, "test.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    (l.world, l.steps)
}

const R: f64 = 1e-3;
const RHO: f64 = 2650.0;

fn sphere_mass(r: f64) -> f64 {
    RHO * 4.0 / 3.0 * std::f64::consts::PI * r.powi(3)
}

/// Two equal spheres approach head-on at ±0.1 m/s without damping or gravity.
/// Returns (contact duration, restitution, kn).
fn head_on(normal: &str) -> (f64, f64, f64) {
    let toml = format!(
        r#"
materials = "none"
[simulation]
steps = 4000
dt = 5e-8
gravity = [0, 0, 0]
damping = 0.0
[[material]]
name = "g"
density = {RHO}
[[pair]]
materials = ["g", "g"]
normal = {normal}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
[[sphere]]
centre = [-1.0005e-3, 0, 0]
radius = {R}
material = "g"
velocity = [0.1, 0, 0]
[[sphere]]
centre = [1.0005e-3, 0, 0]
radius = {R}
material = "g"
velocity = [-0.1, 0, 0]
"#
    );
    let (mut w, steps) = world(&toml);
    let dt = w.params.dt;
    let mut prev_overlap = f64::NAN;
    let (mut t_in, mut t_out) = (f64::NAN, f64::NAN);
    let mut kn = 0.0;
    for _ in 0..steps {
        w.compute_forces();
        let p = &w.state.spheres.pos;
        let overlap = 2.0 * R - (p[1] - p[0]).norm();
        // Contact start/end by linear interpolation of the overlap between steps.
        if prev_overlap <= 0.0 && overlap > 0.0 {
            t_in = w.time - dt * overlap / (overlap - prev_overlap);
        }
        if prev_overlap > 0.0 && overlap <= 0.0 && t_out.is_nan() {
            t_out = w.time - dt * overlap / (overlap - prev_overlap);
        }
        if let Some(k) = (0..w.contacts.len()).find(|&k| w.contacts.touching(k)) {
            kn = w.contacts.hist[k].kn;
        }
        prev_overlap = overlap;
        w.integrate();
    }
    let v = &w.state.bodies.vel;
    let e = (v[1].x - v[0].x).abs() / 0.2;
    (t_out - t_in, e, kn)
}

#[test]
fn two_sphere_normal_impact_duration_and_restitution_both_rules() {
    // pfc: kn = π r² E*/(2r); yade: kn = 2 E* r r/(2r) = E* r.
    for (normal, kn_expected) in [
        (
            r#"{ model = "linear", e_star = 1e7, rule = "pfc" }"#,
            std::f64::consts::PI * R * 1e7 / 2.0,
        ),
        (
            r#"{ model = "linear", e_star = 1e7, rule = "yade" }"#,
            1e7 * R,
        ),
    ] {
        let (t, e, kn) = head_on(normal);
        assert!(
            (kn - kn_expected).abs() < 1e-9 * kn_expected,
            "kn {kn} vs {kn_expected}"
        );
        let m_star = sphere_mass(R) / 2.0;
        let t_exact = std::f64::consts::PI * (m_star / kn).sqrt();
        // Leapfrog on a linear spring: period error O((ω dt)²) ≈ 1e-5 here; interpolation of the
        // crossing is O(dt²/T²). 0.5 % is the issue's bound, far above both.
        assert!(
            (t / t_exact - 1.0).abs() < 5e-3,
            "duration {t} vs {t_exact}"
        );
        // Undamped elastic contact: restitution 1; leapfrog is symplectic, error O((ω dt)²).
        assert!((e - 1.0).abs() < 5e-3, "restitution {e}");
        eprintln!(
            "{normal}: duration error {:.2e}, restitution error {:.2e}",
            t / t_exact - 1.0,
            e - 1.0
        );
    }
}

#[test]
fn sphere_resting_on_plane_carries_its_weight() {
    let toml = format!(
        r#"
[simulation]
steps = 60000
dt = 2e-7
damping = 0.7
[[wall]]
name = "floor"
material = "wall"
shape = {{ kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }}
[[sphere]]
centre = [0, 0, {R}]
radius = {R}
material = "sand"
"#
    );
    let (mut w, steps) = world(&toml);
    for _ in 0..steps {
        w.step();
    }
    w.compute_forces();
    let weight = sphere_mass(R) * 9.81;
    let fz = w.walls[0].force.z;
    // Local damping removes the oscillation exponentially (factor ~0.3 per cycle, ~1000 cycles
    // here), so what remains is round-off: 1e-6 is the issue's bound.
    assert!(
        ((-fz) / weight - 1.0).abs() < 1e-6,
        "wall force {fz} vs weight {weight}"
    );
}

/// A sphere on a plane with gravity tilted by θ (equivalent to an incline), no damping.
/// Returns the measured down-slope acceleration.
fn incline(theta_deg: f64, mu: f64) -> f64 {
    let th = theta_deg.to_radians();
    let g = 9.81;
    let kn = 1e4;
    let m = sphere_mass(R);
    let delta = m * g * th.cos() / kn;
    let toml = format!(
        r#"
materials = "none"
[simulation]
duration = 0.05
dt = 1e-6
damping = 0.0
gravity = [{gx}, 0, {gz}]
[[material]]
name = "g"
density = {RHO}
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "w"]
normal = {{ model = "linear_fixed", kn = {kn} }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = {mu} }}
[[pair]]
materials = ["g", "g"]
normal = {{ model = "linear_fixed", kn = {kn} }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = {mu} }}
[[wall]]
name = "slope"
material = "w"
shape = {{ kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }}
[[sphere]]
centre = [0, 0, {z}]
radius = {R}
material = "g"
"#,
        gx = g * th.sin(),
        gz = -g * th.cos(),
        z = R - delta
    );
    let (mut w, steps) = world(&toml);
    for _ in 0..steps {
        w.step();
    }
    let t = w.time;
    let x = w.state.bodies.pos[0].x;
    2.0 * x / (t * t)
}

#[test]
fn incline_rolls_without_slip_or_slides() {
    let g = 9.81;
    // tan 20° = 0.36 < 3.5·0.5: pure rolling, a = 5/7 g sin θ.
    let a = incline(20.0, 0.5);
    let want = 5.0 / 7.0 * g * 20f64.to_radians().sin();
    // The shear spring starts unloaded and rings at √(ks/m*) ~ 2 kHz about the rolling solution;
    // averaged over 0.05 s (≈100 periods) the ringing contributes < 0.3 %. Tolerance 1 %.
    assert!(
        (a / want - 1.0).abs() < 1e-2,
        "rolling a = {a}, expected {want}"
    );
    // tan 30° = 0.58 > 3.5·0.1: sliding, a = g (sin θ − μ cos θ).
    let a = incline(30.0, 0.1);
    let th = 30f64.to_radians();
    let want = g * (th.sin() - 0.1 * th.cos());
    // Sliding at the Coulomb cap is exact once sliding starts (within a few spring periods).
    assert!(
        (a / want - 1.0).abs() < 1e-2,
        "sliding a = {a}, expected {want}"
    );
}

fn free_clump(omega_body: [f64; 3], steps: u64, dt: f64) -> (World, Vec<Vec3>) {
    free_clump_with(omega_body, steps, dt, "fincham")
}

fn free_clump_with(omega_body: [f64; 3], steps: u64, dt: f64, scheme: &str) -> (World, Vec<Vec3>) {
    // Three unequal spheres in an L: three distinct principal moments.
    let toml = format!(
        r#"
[simulation]
steps = 1
dt = {dt}
damping = 0.0
gravity = [0, 0, 0]
rotation_scheme = "{scheme}"
[[clump]]
material = "sand"
spheres = [[0, 0, 0, 1e-3], [1.6e-3, 0, 0, 0.8e-3], [0, 2.6e-3, 0, 0.5e-3]]
"#
    );
    let (mut w, _) = world(&toml);
    let n = steps;
    let q = w.state.bodies.ori[0];
    let wb = Vec3::new(omega_body[0], omega_body[1], omega_body[2]);
    let wg = q.transform_vector(&wb);
    let i = w.state.bodies.inertia[0];
    w.state.bodies.omega[0] = wg;
    w.state.bodies.ang_mom[0] = q.transform_vector(&i.component_mul(&wb));
    let mut body_omega = Vec::new();
    for k in 0..n {
        w.step();
        if k % 100 == 0 {
            body_omega
                .push(w.state.bodies.ori[0].inverse_transform_vector(&w.state.bodies.omega[0]));
        }
    }
    (w, body_omega)
}

fn rot_energy(w: &World) -> f64 {
    let b = &w.state.bodies;
    let lb = b.ori[0].inverse_transform_vector(&b.ang_mom[0]);
    0.5 * lb.dot(&lb.component_div(&b.inertia[0]))
}

#[test]
fn torque_free_clump_conserves_momentum_and_energy_and_tumbles_about_intermediate_axis() {
    let big = 250.0;
    let eps = 1e-2 * big;
    let (w0, _) = free_clump([eps, big, eps], 0, 2e-6);
    let l0 = w0.state.bodies.ang_mom[0];
    let e0 = rot_energy(&w0);
    let (w, om) = free_clump([eps, big, eps], 100_000, 2e-6);
    let l = w.state.bodies.ang_mom[0];
    // L is the integrator's state and torque-free it is updated by +dt·0: exact up to round-off.
    assert!(
        (l - l0).norm() / l0.norm() < 1e-12,
        "L drift {}",
        (l - l0).norm() / l0.norm()
    );
    // The Fincham leapfrog (orientation at n+½ maps L(n+½)) conserves the energy of a free body
    // to round-off here (measured 3e-13 over 1e5 steps); 1e-6 is the issue's bound.
    let e = rot_energy(&w);
    assert!((e / e0 - 1.0).abs() < 1e-6, "energy drift {}", e / e0 - 1.0);
    // Intermediate axis (index 1, moments sorted ascending): the spin reverses.
    let min_mid = om.iter().map(|v| v.y).fold(f64::INFINITY, f64::min);
    assert!(
        min_mid < -0.5 * big,
        "intermediate-axis spin never reversed (min {min_mid})"
    );
    // Smallest and largest axes: stable, the spin stays near its start.
    for axis in [0usize, 2] {
        let mut start = [eps, eps, eps];
        start[axis] = big;
        let (_, om) = free_clump(start, 100_000, 2e-6);
        let min = om.iter().map(|v| v[axis]).fold(f64::INFINITY, f64::min);
        // For a 1 % perturbation the precession keeps the component within ~1e-3 of |ω|.
        assert!(min > 0.98 * big, "axis {axis} not stable: min {min}");
    }
}

#[test]
fn yade_rotation_scheme_is_first_order_in_energy() {
    // YADE's leapfrogAsphericalRotate maps L(n+½) with q(n): the energy error is O(|ω|dt).
    // Halving dt halves it (ratio 2, not 4): the reason clump cross-checks select this scheme.
    let drift = |dt: f64| {
        let (w0, _) = free_clump_with([1.0, 100.0, 1.0], 0, dt, "yade");
        let (w, _) = free_clump_with([1.0, 100.0, 1.0], (0.05 / dt) as u64, dt, "yade");
        (rot_energy(&w) / rot_energy(&w0) - 1.0).abs()
    };
    let (a, b) = (drift(2e-6), drift(1e-6));
    eprintln!("yade scheme energy drift: {a:.3e} at dt 2e-6, {b:.3e} at 1e-6");
    // First order: ratio 2 up to the O(dt²) remainder (measured 2.00).
    assert!((a / b - 2.0).abs() < 0.2, "ratio {}", a / b);
}

#[test]
fn two_sphere_clump_mass_and_inertia_match_the_exact_union() {
    let (r1, r2, d) = (1e-3, 0.7e-3, 1.2e-3);
    let toml = format!(
        r#"
[simulation]
steps = 1
gravity = [0, 0, 0]
[[clump]]
material = "sand"
spheres = [[0, 0, 0, {r1}], [{d}, 0, 0, {r2}]]
"#
    );
    let (w, _) = world(&toml);
    let (m, xc, i_ax, i_tr) = clump::two_sphere_union_exact(r1, r2, d, RHO);
    let b = &w.state.bodies;
    // The ray-integration of the union converges algebraically; at the default node count it is
    // within 1e-6 (see engine::clump tests), the bound used here.
    assert!(
        (b.mass[0] / m - 1.0).abs() < 1e-6,
        "mass {} vs {m}",
        b.mass[0]
    );
    assert!(
        (b.pos[0].x - xc).abs() < 1e-6 * d,
        "centre {} vs {xc}",
        b.pos[0].x
    );
    let mut mom = [b.inertia[0].x, b.inertia[0].y, b.inertia[0].z];
    mom.sort_by(f64::total_cmp);
    assert!(
        (mom[0] / i_ax - 1.0).abs() < 1e-5,
        "axial {} vs {i_ax}",
        mom[0]
    );
    assert!(
        (mom[1] / i_tr - 1.0).abs() < 1e-5 && (mom[2] / i_tr - 1.0).abs() < 1e-5,
        "transverse {mom:?} vs {i_tr}"
    );
    // The YADE rule counts the lens twice.
    let toml_yade = toml.replace(
        "gravity = [0, 0, 0]",
        "gravity = [0, 0, 0]\nclump_inertia = { rule = \"sum_of_members\" }",
    );
    let (wy, _) = world(&toml_yade);
    let sum = sphere_mass(r1) + sphere_mass(r2);
    assert!((wy.state.bodies.mass[0] / sum - 1.0).abs() < 1e-12);
    assert!(wy.state.bodies.mass[0] > w.state.bodies.mass[0]);
}

/// 1000 undamped frictionless spheres bouncing in a box; returns the largest relative deviation
/// of total energy (kinetic at the synchronised step + elastic) over the run.
fn gas_energy_error(dt: f64) -> f64 {
    let toml = format!(
        r#"
materials = "none"
[simulation]
duration = 0.01
dt = {dt}
damping = 0.0
gravity = [0, 0, 0]
seed = 3
[output]
history_every = 1
[[material]]
name = "g"
density = {RHO}
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "g"]
normal = {{ model = "linear_fixed", kn = 1e4 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.0 }}
[[pair]]
materials = ["g", "w"]
normal = {{ model = "linear_fixed", kn = 1e4 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.0 }}
{walls}
[[generate]]
kind = "random_spheres"
count = 1000
radius_min = 0.4e-3
radius_max = 0.6e-3
material = "g"
region = {{ min = [0, 0, 0], max = [0.02, 0.02, 0.02] }}
"#,
        walls = box_walls("w", 0.02, 0.02)
    );
    let (mut w, steps) = world(&toml);
    // Random velocities from a seeded generator.
    use rand::{Rng, SeedableRng};
    let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
    for v in w.state.bodies.vel.iter_mut() {
        *v = Vec3::new(
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
            rng.gen_range(-1.0..1.0),
        ) * 0.2;
    }
    w.state.update_all_members();
    // The loop on a pool thread: from the test's own thread each step's parallel loops would
    // hand their work over and back (see `parallel::on_worker`).
    sandrubber::parallel::on_worker(|| {
        let mut e0 = f64::NAN;
        let mut worst: f64 = 0.0;
        for _ in 0..steps {
            w.compute_forces();
            let e = w.kinetic_energy_now() + w.elastic_energy();
            if e0.is_nan() {
                e0 = e;
            }
            worst = worst.max((e / e0 - 1.0).abs());
            w.integrate();
        }
        worst
    })
}

#[test]
fn undamped_gas_energy_error_is_bounded_and_scales_as_dt_squared() {
    let dts = [8e-7, 4e-7, 2e-7, 1e-7];
    let errs: Vec<f64> = dts.iter().map(|&dt| gas_energy_error(dt)).collect();
    for (dt, e) in dts.iter().zip(&errs) {
        eprintln!("dt = {dt:e} s: max relative energy error {e:.3e}");
    }
    // Least-squares slope of log(error) against log(dt). The run is chaotic, so each error is a
    // statistic over a different sequence of collisions and neighbouring pairs of dt scatter
    // (ratios 2.5–7 seen); the slope over a factor 8 in dt is robust. Leapfrog is second order:
    // slope 2. Accept 1.7–2.3 (the scatter of the fit seen over seeds is ±0.2).
    let xs: Vec<f64> = dts.iter().map(|d| d.ln()).collect();
    let ys: Vec<f64> = errs.iter().map(|e| e.ln()).collect();
    let slope = sandrubber::analysis::fit::line(&xs, &ys)
        .expect("four points")
        .0;
    eprintln!("order of the energy error: {slope:.2}");
    assert!(errs[0] < 1e-3, "energy error {} not bounded", errs[0]);
    assert!(
        (1.7..2.3).contains(&slope),
        "energy error order {slope}, expected 2"
    );
}

#[test]
fn sphere_bounces_off_the_inside_of_a_cylinder() {
    // A sphere moving radially at 0.1 m/s inside a cylinder of radius 5 mm; sphere–wall contact
    // with the PFC rule kn = π r E*. Duration π√(m/kn), restitution 1 (no damping, no gravity).
    let toml = format!(
        r#"
materials = "none"
[simulation]
steps = 6000
dt = 5e-8
damping = 0.0
gravity = [0, 0, 0]
[[material]]
name = "g"
density = {RHO}
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "w"]
normal = {{ model = "linear", e_star = 1e7 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
[[pair]]
materials = ["g", "g"]
normal = {{ model = "linear", e_star = 1e7 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
[[wall]]
name = "tube"
material = "w"
shape = {{ kind = "cylinder", base = [0, 0, -0.01], axis = [0, 0, 1], radius = 5e-3, height = 0.02 }}
[[sphere]]
centre = [3.99e-3, 0, 0]
radius = {R}
material = "g"
velocity = [0.1, 0, 0]
"#
    );
    let (mut w, steps) = world(&toml);
    let dt = w.params.dt;
    let (mut t_in, mut t_out, mut prev) = (f64::NAN, f64::NAN, f64::NAN);
    for _ in 0..steps {
        w.compute_forces();
        let gap = 5e-3 - w.state.spheres.pos[0].x - R;
        let ov = -gap;
        if prev <= 0.0 && ov > 0.0 {
            t_in = w.time - dt * ov / (ov - prev);
        }
        if prev > 0.0 && ov <= 0.0 && t_out.is_nan() {
            t_out = w.time - dt * ov / (ov - prev);
        }
        prev = ov;
        w.integrate();
    }
    let kn = std::f64::consts::PI * R * 1e7;
    let t_exact = std::f64::consts::PI * (sphere_mass(R) / kn).sqrt();
    // As for the sphere pair: leapfrog period error O((ω dt)²) and O(dt²) interpolation, < 1e-4.
    assert!(
        ((t_out - t_in) / t_exact - 1.0).abs() < 5e-3,
        "duration {} vs {t_exact}",
        t_out - t_in
    );
    let v = w.state.bodies.vel[0];
    assert!(
        (v.x + 0.1).abs() < 5e-4 && v.y.abs() < 1e-12,
        "exit velocity {v:?}"
    );
}

#[test]
fn servo_plate_holds_its_target_force_on_a_packing() {
    // 60 spheres between a floor and a servo plate pushing down with 0.05 N: at equilibrium the
    // plate receives 0.05 N and the floor 0.05 N plus the weight.
    let toml = r#"
materials = "none"
[simulation]
duration = 0.4
dt = 8e-6
damping = 0.7
seed = 2
[[material]]
name = "g"
density = 2650
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "g"]
normal = { model = "linear_fixed", kn = 1e3 }
tangential = { model = "coulomb", kappa = 1.5, mu = 0.5 }
[[pair]]
materials = ["g", "w"]
normal = { model = "linear_fixed", kn = 1e3 }
tangential = { model = "coulomb", kappa = 1.5, mu = 0.0 }
[[wall]]
name = "floor"
material = "w"
shape = { kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }
[[wall]]
name = "plate"
material = "w"
shape = { kind = "plane", point = [0, 0, "12 mm"], normal = [0, 0, -1] }
motion = { kind = "servo", target_force = "0.05 N", gain = 2.0, max_speed = "0.1 m/s" }
[[wall]]
name = "tube"
material = "w"
shape = { kind = "cylinder", base = ["3 mm", "3 mm", "-1 mm"], axis = [0, 0, 1], radius = "3 mm", height = "14 mm" }
[[generate]]
kind = "random_spheres"
count = 60
radius_min = "0.5 mm"
radius_max = "0.6 mm"
material = "g"
region = { min = ["0.9 mm", "0.9 mm", 0], max = ["5.1 mm", "5.1 mm", "11 mm"] }
"#;
    let (mut w, steps) = world(toml);
    for _ in 0..steps {
        w.step();
    }
    w.compute_forces();
    let plate = w.walls[1].force.z;
    let weight: f64 = w.state.bodies.mass.iter().sum::<f64>() * 9.81;
    let floor = -w.walls[0].force.z;
    eprintln!("plate {plate:.5e} N (target 0.05), floor {floor:.5e} N, weight {weight:.3e} N, plate moved {:.3e} m", w.walls[1].displacement.z);
    // The servo's steady state is exact (v = gain·error → 0 when the plate stops); 1 % allows for
    // the residual creep of the damped packing (see the deposition test).
    assert!((plate / 0.05 - 1.0).abs() < 1e-2, "plate force {plate}");
    // Frictionless walls: the floor carries the plate load plus the weight.
    assert!(
        (floor / (0.05 + weight) - 1.0).abs() < 1e-2,
        "floor {floor}"
    );
    assert!(
        w.walls[1].displacement.z < 0.0,
        "the plate moved down onto the packing"
    );
}

/// A sphere rolling on a level plane with PFC rrlinear rolling resistance μr: once the rolling
/// spring is at its cap `μr·R·m·g` the sphere decelerates at `a = −(5/7)·μr·g` (rolling without
/// slip: `m·a = F`, `I·a/R = −F·R − M_r`, `I = 2/5·m·R²`).
fn rolling_deceleration(mu_r: f64) -> f64 {
    let (kn, v0, g) = (1e4, 0.1, 9.81);
    let m = sphere_mass(R);
    let delta = m * g / kn;
    let toml = format!(
        r#"
materials = "none"
[simulation]
duration = 0.06
dt = 1e-6
damping = 0.0
gravity = [0, 0, -{g}]
[[material]]
name = "g"
density = {RHO}
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "w"]
normal = {{ model = "linear_fixed", kn = {kn} }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
rolling = {{ model = "rrlinear", mu_r = {mu_r} }}
[[pair]]
materials = ["g", "g"]
normal = {{ model = "linear_fixed", kn = {kn} }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
[[wall]]
name = "floor"
material = "w"
shape = {{ kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }}
[[sphere]]
centre = [0, 0, {z}]
radius = {R}
material = "g"
velocity = [{v0}, 0, 0]
omega = [0, {w0}, 0]
"#,
        z = R - delta,
        w0 = v0 / R
    );
    let (mut w, steps) = world(&toml);
    let mut samples = Vec::new();
    for k in 0..steps {
        w.step();
        if k == 10_000 || k + 1 == steps {
            samples.push((w.time, w.state.bodies.vel[0].x));
        }
    }
    (samples[1].1 - samples[0].1) / (samples[1].0 - samples[0].0)
}

#[test]
fn rolling_resistance_decelerates_a_rolling_sphere_at_five_sevenths_mu_r_g() {
    for mu_r in [0.05, 0.2] {
        let a = rolling_deceleration(mu_r);
        let want = -5.0 / 7.0 * mu_r * 9.81;
        // Measured from 10 ms on (the rolling spring reaches its cap within ~0.1 ms; the shear
        // spring rings at ~2 kHz with an amplitude that averages out over 50 ms to < 0.5 %).
        assert!(
            (a / want - 1.0).abs() < 1e-2,
            "μr = {mu_r}: a = {a}, expected {want}"
        );
    }
    // Without rolling resistance the sphere keeps rolling at constant speed.
    let a = rolling_deceleration(0.0);
    assert!(a.abs() < 1e-3, "μr = 0: a = {a}");
}
