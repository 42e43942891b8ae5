//! Rubber fibres (7 spheres + parallel bonds) against the analytic answers of the discrete chain.

use sandrubber::analysis::{fibre, fit};
use sandrubber::engine::state::dof;
use sandrubber::engine::world::World;
use sandrubber::engine::Vec3;
use sandrubber::io::config;
use std::f64::consts::PI;
use std::path::Path;

const R: f64 = 0.5e-3;
const S: f64 = 0.5e-3; // centre spacing of a 4 mm fibre of 1 mm spheres
const KN_BAR: f64 = 9e8;

fn k_bond() -> f64 {
    KN_BAR * PI * R * R
}
fn k_rot() -> f64 {
    KN_BAR * PI * R.powi(4) / 4.0
}
fn k_twist() -> f64 {
    KN_BAR * PI * R.powi(4) / 2.0
}
fn sphere_mass() -> f64 {
    1700.0 * 4.0 / 3.0 * PI * R.powi(3)
}

/// One rubber fibre along `dir`, no gravity; Table 1 materials and bond law.
fn fibre_world(dir: [f64; 3], damping: f64, linear_part: &str) -> World {
    let toml = format!(
        r#"
[simulation]
steps = 1
damping = {damping}
gravity = [0, 0, 0]
[bond]
kn_bar = 9e8
ks_bar = 9e8
linear_part = "{linear_part}"
[[fibre]]
material = "rubber"
centre = [0, 0, 0]
direction = {dir:?}
length = "4 mm"
width = "1 mm"
"#
    );
    config::from_str(&toml, "fibre.toml", Path::new("."))
        .unwrap_or_else(|e| panic!("{e}"))
        .world
}

/// Pulls the last sphere at constant speed with the first fixed; returns the fitted stiffness
/// (N/m) of force against elongation over the second half of the pull.
fn tension_stiffness(linear_part: &str) -> f64 {
    let mut w = fibre_world([0.0, 0.0, 1.0], 0.7, linear_part);
    let v = 1e-3;
    w.state.bodies.blocked[0] = dof::ALL;
    w.state.bodies.blocked[6] = dof::ALL;
    w.state.bodies.vel[6] = Vec3::new(0.0, 0.0, v);
    w.state.update_all_members();
    let dt = w.params.dt;
    let steps = (4e-5 / v / dt) as usize; // 1 % strain of the 4 mm fibre
    let (mut xs, mut fs) = (Vec::new(), Vec::new());
    for k in 0..steps {
        w.compute_forces();
        if k > steps / 2 {
            xs.push(w.state.bodies.pos[6].z - w.state.bodies.pos0[6].z);
            fs.push(-w.state.bodies.force[6].z);
        }
        w.integrate();
    }
    fit::line(&xs, &fs).expect("the pull recorded points").0
}

#[test]
fn axial_stiffness_is_six_bond_springs_in_series_plus_the_contact_part_when_bilateral() {
    let k_contact = PI * R * R * 1.1e6 / (2.0 * R); // PFC rule, rubber–rubber E* = 1.1 MPa
    for (part, link) in [
        ("compression", k_bond()),
        ("none", k_bond()),
        ("bilateral", k_bond() + k_contact),
    ] {
        let k = tension_stiffness(part);
        let want = link / 6.0;
        let e_app = k * 4e-3 / 1e-6; // apparent Young's modulus on the 1 mm² section
        eprintln!(
            "linear_part = {part}: k = {k:.3} N/m (analytic {want:.3}), apparent E = {:.3} MPa",
            e_app / 1e6
        );
        // Quasi-static pull (1 mm/s against an axial wave time of ~0.2 ms): the inertial and
        // damping forces of the free spheres are ~1e-4 of the spring force. 0.5 %.
        assert!(
            (k / want - 1.0).abs() < 5e-3,
            "{part}: k = {k}, expected {want}"
        );
    }
}

/// Static deflection of the discrete chain: sphere 0 clamped, force `f` (z) on sphere 6.
/// Bond k (between spheres k and k+1, centre at (k+½)s) carries shear `f` and moment
/// `M_k = f·(6 − k − ½)·s`; with `φ` the rotations, `φ_{k+1} − φ_k = M_k/k_r` and the shear slip
/// at the bond centre `w_{k+1} − w_k − (φ_k + φ_{k+1})·s/2 = f/(k̄s·A')`.
fn chain_deflection(f: f64) -> f64 {
    let mut phi = 0.0;
    let mut w = 0.0;
    let ks = KN_BAR * PI * R * R;
    for k in 0..6 {
        let m = f * (6.0 - k as f64 - 0.5) * S;
        let phi_next = phi + m / k_rot();
        w += f / ks + (phi + phi_next) * S / 2.0;
        phi = phi_next;
    }
    w
}

#[test]
fn cantilever_tip_deflection_matches_the_chain_of_rotational_and_shear_springs() {
    let mut w = fibre_world([1.0, 0.0, 0.0], 0.7, "compression");
    w.state.bodies.blocked[0] = dof::ALL;
    let f = 1e-5;
    w.external.push((6, Vec3::new(0.0, 0.0, f), Vec3::zeros()));
    for _ in 0..60_000 {
        w.step();
    }
    let tip = w.state.bodies.pos[6].z;
    let want = chain_deflection(f);
    let bending_only = f * S * S / k_rot() * (0..6).map(|k| (5.5 - k as f64).powi(2)).sum::<f64>();
    eprintln!("tip deflection {tip:.5e} m; chain (bending + shear) {want:.5e}; bending springs only {bending_only:.5e}");
    // Small deflection (0.1 % of the length, geometric non-linearity ~1e-6) and the damped
    // approach to rest (60k steps ≈ 40 periods of the first bending mode): 1 %.
    assert!((tip / want - 1.0).abs() < 1e-2, "tip {tip} vs {want}");
}

#[test]
fn twist_angle_is_six_torsion_springs_in_series() {
    let mut w = fibre_world([1.0, 0.0, 0.0], 0.7, "compression");
    w.state.bodies.blocked[0] = dof::ALL;
    let t = 1e-8;
    w.external.push((6, Vec3::zeros(), Vec3::new(t, 0.0, 0.0)));
    for _ in 0..60_000 {
        w.step();
    }
    let q = w.state.bodies.ori[6];
    let angle = q.scaled_axis().x;
    let want = 6.0 * t / k_twist();
    eprintln!("twist {angle:.5e} rad, analytic {want:.5e}");
    // Static, linear (angle 1e-3 rad): 1 % for the damped approach to rest.
    assert!((angle / want - 1.0).abs() < 1e-2, "twist {angle} vs {want}");
}

#[test]
fn axial_oscillation_has_the_frequency_of_the_free_chain() {
    // Free–free chain of 7 masses and 6 springs: ω_1 = 2√(k/m)·sin(π/14), mode shape
    // u_k ∝ −cos(π(k + ½)/7). With the paper's geometry, spheres k and k+2 touch at rest, so any
    // compression engages their contacts and the chain is stiffer in compression: only the first
    // half-cycle, in tension throughout (every segment stretches in mode 1), is linear. Its length
    // is π/ω_1. Bond alone (linear_part = "none"), no damping.
    let mut w = fibre_world([0.0, 0.0, 1.0], 0.0, "none");
    for k in 0..7 {
        w.state.bodies.vel[k] = Vec3::new(0.0, 0.0, -1e-4 * (PI * (k as f64 + 0.5) / 7.0).cos());
    }
    w.state.update_all_members();
    let dt = w.params.dt;
    let omega = 2.0 * (k_bond() / sphere_mass()).sqrt() * (PI / 14.0).sin();
    let half = PI / omega;
    let mut prev = 0.0;
    let mut end = f64::NAN;
    for k in 0..(2.0 * half / dt) as usize {
        w.compute_forces();
        let p = &w.state.bodies.pos;
        let l = p[6].z - p[0].z - 6.0 * S;
        if k > 10 && prev > 0.0 && l <= 0.0 {
            end = w.time - dt * l / (l - prev);
            break;
        }
        prev = l;
        w.integrate();
    }
    eprintln!("tension half-period {end:.5e} s, analytic {half:.5e} s");
    // Leapfrog period error (ω dt)²/24 ~ 1e-5 plus the interpolated crossing: 0.5 %.
    assert!(
        (end / half - 1.0).abs() < 5e-3,
        "half period {end} vs {half}"
    );
}

#[test]
fn descriptors_of_a_fibre_at_rest_and_under_known_tension() {
    let mut w = fibre_world([0.0, 0.0, 1.0], 0.7, "compression");
    w.compute_forces();
    let d = fibre::descriptors(&w);
    // Straight and unloaded: ᾱ = 180°, l/l0 = 1, no bond force (a fibre at rest carries none,
    // whatever the overlap of its spheres).
    assert!((d.mean_bending_angle - 180.0).abs() < 1e-9);
    assert!((d.length_ratio - 1.0).abs() < 1e-12);
    assert!(
        w.state.spheres.force.iter().all(|f| f.norm() < 1e-15),
        "a fibre at rest carries no force"
    );
    assert!(d.r_tc.is_nan() && d.a_t.is_nan());
    // Stretch statically by 1 %: every bond carries k_bond·Δ/6 in tension; R_TC = ∞.
    let mut w = fibre_world([0.0, 0.0, 1.0], 0.7, "compression");
    w.state.bodies.blocked[0] = dof::ALL;
    w.state.bodies.blocked[6] = dof::ALL;
    w.state.bodies.vel[6] = Vec3::new(0.0, 0.0, 1e-3);
    w.state.update_all_members();
    let steps = (3e-5 / 1e-3 / w.params.dt) as usize;
    for _ in 0..steps {
        w.step();
    }
    w.state.bodies.vel[6] = Vec3::zeros();
    for _ in 0..20_000 {
        w.step();
    }
    w.compute_forces();
    let elong = w.state.bodies.pos[6].z - w.state.bodies.pos0[6].z;
    let states = fibre::fibre_states(&w);
    let want = k_bond() * elong / 6.0;
    for n in &states[0].axial_forces {
        // Static after 20k damped steps: 0.5 %.
        assert!((n / want - 1.0).abs() < 5e-3, "bond force {n} vs {want}");
    }
    let d = fibre::descriptors(&w);
    assert!(
        (d.length_ratio - (1.0 + elong / 3e-3)).abs() < 1e-6,
        "l/l0 {}",
        d.length_ratio
    );
    assert!(d.r_tc.is_infinite());
}
