//! Blow-up detection (src/engine/health.rs): a step above critical, spheres inserted inside each
//! other and a NaN are each stopped with a diagnosis naming the step, the body and the likely
//! cause; a healthy run of the same pair is never flagged; the CLI keeps the outputs written
//! before the blow-up.

use sandrubber::engine::clump::{self, InertiaRule};
use sandrubber::engine::health;
use sandrubber::engine::state::{BodySpec, State};
use sandrubber::engine::world::{MaterialTable, Params, World};
use sandrubber::engine::Vec3;
use sandrubber::physics::contact::{Normal, PairLaw, Tangential};
use std::path::Path;
use std::process::Command;

const R: f64 = 0.5e-3;
const KN: f64 = 1e4;
const RHO: f64 = 2650.0;

/// Two spheres of radius R overlapping by `overlap`·R, at rest, no gravity; dt = `factor`·√(m/kn).
fn pair(overlap: f64, factor: f64) -> World {
    let law = PairLaw {
        normal: Normal::LinearFixed { kn: KN },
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
        density: vec![RHO],
        laws: vec![Some(law)],
    };
    let mut state = State::default();
    for x in [0.0, 2.0 * R - overlap * R] {
        let spec = BodySpec {
            spheres: vec![(Vec3::new(x, 0.0, 0.0), R)],
            material: 0,
            velocity: Vec3::zeros(),
            omega: Vec3::zeros(),
            blocked: 0,
        };
        let p = clump::mass_properties(&spec.spheres, RHO, InertiaRule::default());
        state.add_body(&spec, &p);
    }
    let m = RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3);
    let params = Params {
        dt: factor * (m / KN).sqrt(),
        gravity: Vec3::zeros(),
        damping: 0.0,
        skin: 0.2 * R,
        rotation: Default::default(),
    };
    World::new(state, Vec::new(), materials, params)
}

/// Steps `w` until the check fails or `steps` pass; the failure, if any.
fn run(w: &mut World, steps: u64) -> Option<health::BlowUp> {
    for _ in 0..steps {
        w.step();
        if let Err(b) = health::check(w) {
            return Some(b);
        }
    }
    None
}

#[test]
fn a_step_above_critical_is_caught_and_named() {
    // One sphere pressed on a plane by a constant load, so it stays in contact: central
    // differences on the spring are stable for ω·dt < 2 with ω = √(kn/m); dt = 2.5·√(m/kn)
    // makes each step amplify the oscillation about the equilibrium overlap.
    let mut w = pair(-10.0, 2.5);
    w.walls.push(sandrubber::engine::wall::Wall::new(
        "floor",
        sandrubber::engine::wall::WallShape::Plane {
            point: Vec3::new(0.0, 0.0, -R * 0.99),
            normal: Vec3::z(),
        },
        sandrubber::engine::wall::WallMotion::Fixed,
        0,
    ));
    w.external
        .push((0, Vec3::new(0.0, 0.0, -0.01 * KN * R), Vec3::zeros()));
    let b = run(&mut w, 200).expect("an unstable step must be caught");
    let msg = b.to_string();
    eprintln!("{msg}");
    assert!(b.step < 50, "caught late, at step {}", b.step);
    assert!(msg.contains("above this body's critical step"), "{msg}");
    assert!(msg.contains(&format!("step {}", b.step)), "{msg}");
}

#[test]
fn deep_insertion_overlaps_are_caught_and_named() {
    let mut w = pair(0.8, 0.2);
    let b = run(&mut w, 200).expect("an explosive insertion must be caught");
    let msg = b.to_string();
    eprintln!("{msg}");
    assert!(msg.contains("overlap"), "{msg}");
    assert!(msg.contains("inserted inside each other"), "{msg}");
}

#[test]
fn a_nan_is_caught() {
    let mut w = pair(0.01, 0.2);
    w.step();
    w.state.bodies.vel[1].x = f64::NAN;
    w.step();
    let b = health::check(&w).expect_err("a NaN must be caught");
    assert!(b.to_string().contains("NaN"), "{b}");
}

#[test]
fn a_healthy_pair_is_never_flagged() {
    // The same pair at a stable step (0.2·√(m/kn)) and a small overlap: it separates at
    // v ≈ 0.01·R·√(2kn/m), far below a tenth of a radius per step.
    let mut w = pair(0.01, 0.2);
    assert!(run(&mut w, 20_000).is_none());
}

#[test]
fn the_cli_stops_a_blown_up_run_and_keeps_its_outputs() {
    let file = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/blowup/overlap_at_insertion.toml");
    let out = std::env::temp_dir().join(format!("sandrubber-blowup-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&out);
    let o = Command::new(env!("CARGO_BIN_EXE_sandrubber"))
        .args([
            "run",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(!o.status.success());
    assert!(!err.contains("panicked"), "{err}");
    assert!(err.contains("blew up at step"), "{err}");
    assert!(err.contains("inserted inside each other"), "{err}");
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    assert!(hist.lines().count() >= 2, "history.csv lost: {hist}");
    assert!(out.join("manifest.json").exists());
    assert!(out.join("series.pvd").exists());
    let _ = std::fs::remove_dir_all(&out);
}
