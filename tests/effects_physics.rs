//! The catalog's new contact and bond physics against analytic answers: viscous damping
//! (restitution and duration of a linear spring–dashpot impact), Hertz–Mindlin (the force–overlap
//! law and the contact duration of a Hertz impact), cohesion (equilibrium overlap and pull-off),
//! bond breakage (a fibre's breaking load in tension). Each tolerance says where its size comes
//! from.

use sandrubber::engine::state::dof;
use sandrubber::engine::world::World;
use sandrubber::engine::Vec3;
use sandrubber::io::config;
use std::f64::consts::PI;
use std::path::Path;

const R: f64 = 1e-3;
const RHO: f64 = 2650.0;

fn world(toml: &str) -> (World, u64) {
    let l = config::from_str(toml, "test.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    (l.world, l.steps)
}

fn sphere_mass(r: f64) -> f64 {
    RHO * 4.0 / 3.0 * PI * r.powi(3)
}

/// Two equal spheres approaching head-on at ±0.1 m/s, no gravity, no local damping, with the pair
/// law's extra lines `extra`. Returns (contact duration, restitution, largest overlap).
fn head_on(normal: &str, extra: &str) -> (f64, f64, f64) {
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
{extra}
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
    let mut prev = f64::NAN;
    let (mut t_in, mut t_out, mut max_overlap) = (f64::NAN, f64::NAN, 0.0f64);
    for _ in 0..steps {
        w.compute_forces();
        let p = &w.state.spheres.pos;
        let overlap = 2.0 * R - (p[1] - p[0]).norm();
        // Contact start and end by linear interpolation of the overlap between steps.
        if prev <= 0.0 && overlap > 0.0 {
            t_in = w.time - dt * overlap / (overlap - prev);
        }
        if prev > 0.0 && overlap <= 0.0 && t_out.is_nan() {
            t_out = w.time - dt * overlap / (overlap - prev);
        }
        max_overlap = max_overlap.max(overlap);
        prev = overlap;
        w.integrate();
    }
    let v = &w.state.bodies.vel;
    ((t_out - t_in), (v[1].x - v[0].x).abs() / 0.2, max_overlap)
}

#[test]
fn viscous_damping_gives_the_restitution_of_a_linear_spring_dashpot() {
    // Fixed kn = 2e4 N/m: ω = √(kn/m*) ≈ 6e4 rad/s, so ω·dt ≈ 3e-3; the leapfrog's phase
    // error is O((ω dt)²) ≈ 1e-5 and the contact-end interpolation error O(dt/t_c) ≈ 1e-3 of the
    // ≈ 1300-step duration at β = 0.6: 0.5 % covers both with margin.
    let kn = 2e4;
    let m_star = 0.5 * sphere_mass(R);
    let omega = (kn / m_star).sqrt();
    for beta in [0.1, 0.3, 0.6] {
        let (t, e, _) = head_on(
            &format!("{{ model = \"linear_fixed\", kn = {kn} }}"),
            &format!("damping = {{ model = \"viscous\", ratio = {beta} }}"),
        );
        let e_exact = sandrubber::physics::contact::damping_viscous::restitution(beta);
        let t_exact = PI / (omega * (1.0 - beta * beta).sqrt());
        eprintln!("viscous β = {beta}: e {e:.6} vs {e_exact:.6}, t {t:.4e} vs {t_exact:.4e}");
        assert!(
            (e / e_exact - 1.0).abs() < 5e-3,
            "β = {beta}: e = {e}, analytic {e_exact}"
        );
        assert!(
            (t / t_exact - 1.0).abs() < 5e-3,
            "β = {beta}: t = {t}, analytic {t_exact}"
        );
    }
    // Off: the same impact is elastic.
    let (_, e0, _) = head_on(&format!("{{ model = \"linear_fixed\", kn = {kn} }}"), "");
    assert!((e0 - 1.0).abs() < 5e-3);
}

/// `∫₀¹ (1 − x^{5/2})^{-1/2} dx` by Simpson's rule after `x = 1 − u²` (smooth integrand).
fn hertz_integral() -> f64 {
    let n = 2000;
    let f = |u: f64| {
        if u == 0.0 {
            2.0 / 2.5f64.sqrt()
        } else {
            2.0 * u / (1.0 - (1.0 - u * u).powf(2.5)).sqrt()
        }
    };
    let h = 1.0 / n as f64;
    let mut s = f(0.0) + f(1.0);
    for k in 1..n {
        s += f(k as f64 * h) * if k % 2 == 1 { 4.0 } else { 2.0 };
    }
    s * h / 3.0
}

#[test]
fn hertz_impact_has_the_analytic_largest_overlap_and_duration() {
    // Energy balance ½m*v² = ∫Fn dδ = (2/5)·(4/3)E*√R*·δmax^{5/2} gives δmax; the duration is
    // 2·δmax/v·∫₀¹(1 − x^{5/2})^{-1/2}dx. With E* = 1 GPa the stiffest point of the impact has
    // ω·dt ≈ 6e-3, so the leapfrog's error is ~1e-5 and the interpolated contact ends ~1e-4 of
    // the ≈ 720-step duration; 0.5 % for both.
    let e_star = 1e9;
    let (t, e, dmax) = head_on(
        &format!("{{ model = \"hertz\", e_star = {e_star}, poisson = 0.25 }}"),
        "",
    );
    let (m_star, r_star, v) = (0.5 * sphere_mass(R), 0.5 * R, 0.2);
    let d_exact = (15.0 * m_star * v * v / (16.0 * e_star * r_star.sqrt())).powf(0.4);
    let t_exact = 2.0 * d_exact / v * hertz_integral();
    eprintln!("hertz: δmax {dmax:.5e} vs {d_exact:.5e}, t {t:.5e} vs {t_exact:.5e}, e {e:.6}");
    assert!(
        (dmax / d_exact - 1.0).abs() < 5e-3,
        "δmax {dmax} vs {d_exact}"
    );
    assert!(
        (t / t_exact - 1.0).abs() < 5e-3,
        "duration {t} vs {t_exact}"
    );
    // Elastic: restitution 1 within the time-step error.
    assert!((e - 1.0).abs() < 5e-3, "restitution {e}");
}

/// A sphere touching a plane wall (normal `wall_normal` into the domain), gravity −z, local
/// damping 0.7, cohesion `c` on the sphere–wall pair, initial overlap `d0`; returns the overlap
/// and the sphere's displacement after 0.2 s.
fn cohesive_sphere(wall_normal: f64, c: f64, d0: f64) -> (f64, f64) {
    let z0 = wall_normal * (R - d0);
    let toml = format!(
        r#"
materials = "none"
[simulation]
duration = "0.2 s"
dt = 2e-6
gravity = [0, 0, -9.81]
damping = 0.7
[[material]]
name = "g"
density = {RHO}
[[material]]
name = "w"
density = 7850
[[pair]]
materials = ["g", "w"]
normal = {{ model = "linear_fixed", kn = 1e4 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
cohesion = {{ model = "constant", stress = {c} }}
[[pair]]
materials = ["g", "g"]
normal = {{ model = "linear_fixed", kn = 1e4 }}
tangential = {{ model = "coulomb", kappa = 1.5, mu = 0.5 }}
[[wall]]
name = "plane"
material = "w"
shape = {{ kind = "plane", point = [0, 0, 0], normal = [0, 0, {wall_normal}] }}
[[sphere]]
centre = [0, 0, {z0}]
radius = {R}
material = "g"
"#
    );
    let (mut w, steps) = world(&toml);
    for _ in 0..steps {
        w.step();
    }
    let z = w.state.bodies.pos[0].z;
    (R - z.abs(), z - z0)
}

#[test]
fn cohesion_sets_the_equilibrium_overlap_and_the_pull_off_force() {
    let weight = sphere_mass(R) * 9.81;
    let kn = 1e4;
    let area = PI * R * R;
    // On a floor: δ = (W + F_c)/kn. After 0.2 s of local damping the residual motion is far
    // below 1e-6 of δ (the damped decay per period is e^(−0.7·…) over ~2000 periods); 1e-6.
    let c = 2.0 * weight / area; // F_c = 2 W
    let (d, _) = cohesive_sphere(1.0, c, 1e-7);
    let exact = (weight + c * area) / kn;
    assert!(
        (d / exact - 1.0).abs() < 1e-6,
        "floor overlap {d} vs {exact}"
    );
    // Under a ceiling with F_c = 2 W it hangs at δ = (F_c − W)/kn; it starts at half that
    // overlap, so it is pulled in (a larger start would push it off: no range beyond contact).
    let exact = (c * area - weight) / kn;
    let (d, _) = cohesive_sphere(-1.0, c, 0.5 * exact);
    assert!(
        (d / exact - 1.0).abs() < 1e-6,
        "hanging overlap {d} vs {exact}"
    );
    // With F_c = W/2 the pull-off force is below the weight: it falls (½g·t² ≈ 0.2 m in 0.2 s
    // with damping 0.7 reducing the acceleration to 0.3 g: at least 1 cm).
    let (_, dz) = cohesive_sphere(-1.0, 0.5 * weight / area, 1e-9);
    assert!(dz < -1e-2, "the sphere should fall, moved {dz}");
}

#[test]
fn a_fibre_in_tension_breaks_at_the_bond_strength_times_its_area() {
    // 7 spheres of 0.5 mm, bond radius λ̄·r = 0.5 mm: breaking load σt·π·R̄² in pure tension
    // (no bending: the pull is along the axis). The force at the end sphere is read each step at
    // a pull of 1 mm/s: the bond force grows by k̄n·A'·v·dt ≈ 7e-7·… per step, a relative
    // step of ~1e-5 of the breaking load; local damping 0.7 keeps the chain quasi-static
    // (inertial forces ~ m·v/t ≪ 1e-3 of the load). 1 %.
    let sigma_t = 1e5;
    let toml = format!(
        r#"
[simulation]
steps = 1
damping = 0.7
gravity = [0, 0, 0]
[bond]
kn_bar = 9e8
ks_bar = 9e8
tensile_strength = {sigma_t}
cohesion = {sigma_t}
linear_part = "none"
[[fibre]]
material = "rubber"
centre = [0, 0, 0]
direction = [0, 0, 1]
length = "4 mm"
width = "1 mm"
"#
    );
    let mut w = config::from_str(&toml, "fibre.toml", Path::new("."))
        .unwrap_or_else(|e| panic!("{e}"))
        .world;
    let v = 1e-3;
    w.state.bodies.blocked[0] = dof::ALL;
    w.state.bodies.blocked[6] = dof::ALL;
    w.state.bodies.vel[6] = Vec3::new(0.0, 0.0, v);
    w.state.update_all_members();
    let r = 0.5e-3;
    let load = sigma_t * PI * r * r;
    // Time to reach it through 6 bonds in series (k = k̄n·A'/6): ~0.34 ms of pull; allow 3×.
    let k_chain = 9e8 * PI * r * r / 6.0;
    let steps = (3.0 * load / k_chain / v / w.params.dt) as usize;
    let mut peak = 0.0f64;
    let mut broke = false;
    for _ in 0..steps {
        w.compute_forces();
        let f = -w.state.bodies.force[6].z;
        peak = peak.max(f);
        if peak > 0.0 && f < 0.01 * peak {
            broke = true;
            break;
        }
        w.integrate();
    }
    assert!(
        broke,
        "the fibre did not break (peak {peak} N, load {load} N)"
    );
    // The broken bonds' pairs are ordinary contacts again; the intact ones stay bonded.
    let mut broken = 0;
    for (p, b) in w.bonds.pairs.iter().zip(&w.bonds.state) {
        let k = w.contacts.pairs.binary_search(p).expect("bond pair listed");
        assert_eq!(w.contacts.gates()[k].part.is_some(), b.intact, "pair {p:?}");
        broken += usize::from(!b.intact);
    }
    assert!(broken > 0);
    eprintln!("bond breakage: peak {peak:.6e} N vs σt·πR̄² = {load:.6e} N");
    assert!(
        (peak / load - 1.0).abs() < 1e-2,
        "breaking load {peak} N vs {load} N"
    );
}
