//! Cross-check against YADE and LIGGGHTS: every case is run by our engine and compared with its
//! committed reference in `reference/<case>/` (fails beyond the case's tolerances), and the summary
//! table is snapshot (`tests/snapshots/`, numbers rounded by `compare::rounded` so the snapshot is
//! the same on every machine). When `yade` (and `liggghts`) is on the PATH, the quick cases are
//! also run live and must reproduce the committed references within the same tolerances; when it
//! is absent, one line says the committed references were used. The statistical cases (the
//! depositions 6 and 7 and the mini direct shear 9) are compared with their committed references
//! only (live they take ~3 min and ~3 min: `sandrubber crosscheck --all --live`).

use sandrubber::harness::{self, cases::Code, compare, external, Options};
use std::path::PathBuf;

fn out_dir(tag: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandrubber-test-crosscheck-{}-{tag}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    d
}

fn options(out: PathBuf, live: Vec<Code>) -> Options {
    Options {
        cases: Vec::new(),
        all: true,
        live,
        write_reference: false,
        out,
        reference_dir: harness::default_reference_dir(),
        artefacts: false,
        jobs: None,
    }
}

#[test]
fn cases_agree_with_committed_references() {
    let out = out_dir("committed");
    let opts = options(out.clone(), Vec::new());
    for case in harness::cases::all() {
        let rep = harness::run_case(&case, &opts, &mut |_| {})
            .unwrap_or_else(|e| panic!("case {}: {e}", case.id));
        insta::assert_snapshot!(case.id, rep.text(compare::rounded, false));
        assert!(
            rep.passed(),
            "case {} beyond tolerance:\n{}",
            case.id,
            rep.text(compare::sci, true)
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn live_runs_reproduce_committed_references() {
    let live: Vec<Code> = [Code::Yade, Code::Liggghts]
        .into_iter()
        .filter(|&c| external::available(c))
        .collect();
    if !live.contains(&Code::Yade) {
        println!("yade is not on the PATH: compared against the committed references only");
        return;
    }
    let out = out_dir("live");
    let opts = options(out.clone(), live);
    for case in harness::cases::all().into_iter().filter(|c| c.quick) {
        let rep = harness::run_case(&case, &opts, &mut |_| {})
            .unwrap_or_else(|e| panic!("case {}: {e}", case.id));
        assert!(
            !rep.drift.is_empty(),
            "case {}: no committed reference to compare the live run with:\n{}",
            case.id,
            rep.text(compare::sci, true)
        );
        assert!(
            rep.passed(),
            "case {}: live run beyond tolerance or drifted from the committed reference:\n{}",
            case.id,
            rep.text(compare::sci, true)
        );
    }
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn missing_reference_is_a_clear_error() {
    let out = out_dir("missing");
    let empty = out.join("no-references");
    std::fs::create_dir_all(&empty).unwrap();
    let mut opts = options(out.clone(), Vec::new());
    opts.reference_dir = empty.clone();
    let case = harness::cases::find("settle_damped").unwrap();
    let rep = harness::run_case(&case, &opts, &mut |_| {}).unwrap();
    assert!(!rep.passed());
    let want = empty.join("settle_damped").join("yade_history.csv");
    assert!(
        rep.errors
            .iter()
            .any(|e| e.contains("missing reference file") && e.contains(&*want.to_string_lossy())),
        "{:?}",
        rep.errors
    );
    let _ = std::fs::remove_dir_all(&out);
}

#[test]
fn fibre_state_exports_the_bonds_and_the_tip_load() {
    // Case 8: 6 bonds of r = 0.5 mm spheres, kn = k̄n·A' = 9e8·π·r², kr = k̄n·π·r⁴/4,
    // ktw = k̄s·π·r⁴/2; the pulled sphere is blocked and moves at 1 mm/s.
    let case = harness::cases::find("fibre_tension").unwrap();
    let run = harness::run_ours(&case, 0, None).unwrap();
    let st: serde_json::Value = serde_json::from_str(&run.state_json).unwrap();
    let bonds = st["bonds"].as_array().unwrap();
    assert_eq!(bonds.len(), 6);
    let (r, pi) = (0.5e-3_f64, std::f64::consts::PI);
    for (k, b) in bonds.iter().enumerate() {
        assert_eq!(b["spheres"], serde_json::json!([k, k + 1]));
        let rel = |key: &str, want: f64| (b[key].as_f64().unwrap() / want - 1.0).abs();
        assert!(rel("kn", 9e8 * pi * r * r) < 1e-15, "{b}");
        assert!(rel("ks", 9e8 * pi * r * r) < 1e-15, "{b}");
        assert!(rel("kr", 9e8 * pi * r.powi(4) / 4.0) < 1e-15, "{b}");
        assert!(rel("ktw", 9e8 * pi * r.powi(4) / 2.0) < 1e-15, "{b}");
        assert_eq!(b["linear_part"], "none");
    }
    assert_eq!(st["fibres"][0]["spheres"].as_array().unwrap().len(), 7);
    assert_eq!(st["spheres"][0]["blocked"], "xyzXYZ");
    assert_eq!(st["spheres"][6]["blocked"], "xyzXYZ");
    assert_eq!(st["spheres"][6]["vz"], 1e-3);
    assert!(st.get("loads").is_none());
    // Case 8b: the tip load is exported; cases without fibres have no bond keys.
    let case = harness::cases::find("fibre_cantilever").unwrap();
    let st: serde_json::Value =
        serde_json::from_str(&harness::run_ours(&case, 0, None).unwrap().state_json).unwrap();
    assert_eq!(st["loads"][0]["body"], 6);
    assert_eq!(st["loads"][0]["force"], serde_json::json!([0.0, 0.0, 1e-5]));
    let case = harness::cases::find("settle_damped").unwrap();
    let st: serde_json::Value =
        serde_json::from_str(&harness::run_ours(&case, 0, None).unwrap().state_json).unwrap();
    assert!(st.get("bonds").is_none() && st.get("fibres").is_none() && st.get("loads").is_none());
}

#[test]
fn asymmetric_clumps_need_their_frame_steered_in_yade() {
    // Case 5: YADE's clump frame (centre of the summed member volumes, overlaps counted twice) is
    // not the union's for these clumps, which is why the YADE script steers it (reference/README.md):
    // the exported centre must differ from the sum-of-members centre by far more than the 1e-12·r
    // the script then requires, and the exported tensor must be R·diag(I)·Rᵀ.
    let case = harness::cases::find("clump_collision").unwrap();
    let st: serde_json::Value =
        serde_json::from_str(&harness::run_ours(&case, 0, None).unwrap().state_json).unwrap();
    let spheres = st["spheres"].as_array().unwrap();
    let clumps = st["clumps"].as_array().unwrap();
    assert_eq!(clumps.len(), 2);
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    for c in clumps {
        let (mut vol, mut first) = (0.0, [0.0; 3]);
        for m in c["members"].as_array().unwrap() {
            let s = &spheres[m.as_u64().unwrap() as usize];
            let v = f(&s["r"]).powi(3);
            vol += v;
            for (k, key) in ["x", "y", "z"].into_iter().enumerate() {
                first[k] += v * f(&s[key]);
            }
        }
        let off: f64 = (0..3)
            .map(|k| (first[k] / vol - f(&c["centre"][k])).powi(2))
            .sum::<f64>()
            .sqrt();
        // Measured 1.0e-5 m (clump A, 1 % of its largest radius) and 2.9e-5 m (clump B, 3 %).
        assert!(
            off > 5e-6,
            "clump {}: sum-of-members centre only {off} m off",
            c["id"]
        );
        let q = &c["orientation"];
        let rot = nalgebra::UnitQuaternion::from_quaternion(nalgebra::Quaternion::new(
            f(&q[0]),
            f(&q[1]),
            f(&q[2]),
            f(&q[3]),
        ))
        .to_rotation_matrix();
        let i = nalgebra::Matrix3::from_diagonal(&nalgebra::Vector3::new(
            f(&c["inertia"][0]),
            f(&c["inertia"][1]),
            f(&c["inertia"][2]),
        ));
        let ig = rot.matrix() * i * rot.matrix().transpose();
        for a in 0..3 {
            for b in 0..3 {
                let d = (ig[(a, b)] - f(&c["inertia_tensor"][a][b])).abs();
                assert!(d < 1e-14 * ig.trace(), "clump {}: {d}", c["id"]);
            }
        }
    }
    // Case 8c: the twisting moment is exported as a load, the fibre starts at rest.
    let case = harness::cases::find("fibre_twist").unwrap();
    let st: serde_json::Value =
        serde_json::from_str(&harness::run_ours(&case, 0, None).unwrap().state_json).unwrap();
    assert_eq!(st["loads"][0]["body"], 6);
    assert_eq!(st["loads"][0]["force"], serde_json::json!([0.0, 0.0, 0.0]));
    assert_eq!(
        st["loads"][0]["moment"],
        serde_json::json!([0.0, 0.0, 5e-7])
    );
    assert_eq!(st["spheres"][0]["blocked"], "xyzXYZ");
    assert!(spheres_at_rest(&st));
}

fn spheres_at_rest(st: &serde_json::Value) -> bool {
    st["spheres"].as_array().unwrap().iter().all(|s| {
        ["vx", "vy", "vz", "wx", "wy", "wz"]
            .iter()
            .all(|k| s[*k].as_f64() == Some(0.0))
    })
}

#[test]
fn mini_shear_state_maps_the_split_box_onto_facets_and_exports_the_servo() {
    // Case 9: the prepared specimen of seed 1 (our shear scenario), exported as the case exports
    // it. Every wall must be mapped (planes one facet, the two rings and two rim faces 2·N facets
    // each), the polygon within the stated deviation of the circle, and the servo's target the
    // normal stress times the nominal area.
    use harness::{shear_case, state, yade_map};
    let case = harness::cases::find("mini_shear").unwrap();
    let p = shear_case::prepare(1).unwrap();
    let st = state::export(
        &p.world,
        case.id,
        case.title,
        1,
        p.steps,
        p.record_every,
        0,
        &case.columns,
    );
    let y = st
        .yade
        .as_ref()
        .unwrap_or_else(|| panic!("{:?}", st.yade_unmapped));
    assert_eq!(y.rings.len(), 4);
    let n = y.rings[0].segments;
    assert_eq!(y.facets.len(), 2 + 4 * 2 * n);
    let r_min = p
        .world
        .state
        .spheres
        .radius
        .iter()
        .cloned()
        .fold(f64::INFINITY, f64::min);
    for r in &y.rings {
        assert!(r.max_deviation <= yade_map::RING_DEVIATION * r_min, "{r:?}");
    }
    // No contact history is carried into the shear stage; the lower half moves, the rest is fixed.
    assert!(p.world.contacts.is_empty() && p.world.wall_contacts.is_empty());
    assert_eq!(p.world.step, 0);
    for (k, w) in p.world.walls.iter().enumerate() {
        let moving = p.walls.lower().contains(&k);
        assert_eq!(w.vel.x != 0.0, moving, "wall {}", w.name);
    }
    let sv = &p.servo;
    let want = 100e3 * std::f64::consts::PI * 0.25 * 8e-3 * 8e-3;
    // Round-off only: the stress and the area are converted from their units once.
    assert!((sv.target / want - 1.0).abs() < 1e-12, "{}", sv.target);
    assert_eq!(sv.wall, p.walls.top);
    let json: serde_json::Value = serde_json::from_str(&{
        let mut st = st;
        st.servo = Some(p.servo.clone());
        st.to_json()
    })
    .unwrap();
    assert_eq!(json["servo"]["gain_every"], 50);
    assert_eq!(json["walls"][2]["shape"]["kind"], "annulus");
}
