//! The `run` subcommand end to end: run folder contents, VTK read back by a real VTK reader,
//! refusal to overwrite, and the manifest.

use std::path::Path;
use std::process::Command;

const SCENARIO: &str = r#"
# 200 sand spheres dropped into a small box (short run for the CLI test).
[simulation]
steps = 3000
seed = 7
[output]
history_every = 100
vtk_every = 1000
[[wall]]
name = "bottom"
material = "wall"
shape = { kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }
[[wall]]
name = "xmin"
material = "wall"
shape = { kind = "plane", point = [0, 0, 0], normal = [1, 0, 0] }
[[wall]]
name = "xmax"
material = "wall"
shape = { kind = "plane", point = ["6 mm", 0, 0], normal = [-1, 0, 0] }
[[wall]]
name = "tube"
material = "wall"
shape = { kind = "cylinder", base = ["3 mm", "3 mm", 0], axis = [0, 0, 1], radius = "3 mm", height = "20 mm" }
[[generate]]
kind = "random_spheres"
count = 200
radius_min = "0.3 mm"
radius_max = "0.4 mm"
material = "sand"
region = { min = ["1 mm", "1 mm", 0], max = ["5 mm", "5 mm", "20 mm"] }
"#;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_sandrubber")
}

#[test]
fn run_writes_a_complete_run_folder_that_vtk_reads() {
    let tmp = std::env::temp_dir().join(format!("sandrubber-cli-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&tmp);
    std::fs::create_dir_all(&tmp).unwrap();
    let sc = tmp.join("drop.toml");
    std::fs::write(&sc, SCENARIO).unwrap();
    let out = tmp.join("run");
    let o = Command::new(bin())
        .args([
            "run",
            sc.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
            "--threads",
            "2",
        ])
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "run failed: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    for f in [
        "manifest.json",
        "scenario.toml",
        "history.csv",
        "series.pvd",
    ] {
        assert!(out.join(f).is_file(), "missing {f}");
    }
    let hist = std::fs::read_to_string(out.join("history.csv")).unwrap();
    let header = hist.lines().next().unwrap();
    for col in [
        "time_s",
        "kinetic_energy_J",
        "coordination",
        "bottom_fz_N",
        "tube_fx_N",
        "bottom_uz_m",
    ] {
        assert!(
            header.split(',').any(|c| c == col),
            "history lacks {col}: {header}"
        );
    }
    assert_eq!(
        hist.lines().count(),
        1 + 30 + 1,
        "header + every 100 steps + the last step"
    );
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["seed"], 7);
    assert_eq!(manifest["steps"], 3000);
    // The .pvd carries physical time: 4 frames (0, 1000, 2000, last) × blocks.
    let pvd = std::fs::read_to_string(out.join("series.pvd")).unwrap();
    assert!(
        pvd.contains("timestep=\"0\"")
            || pvd.contains("timestep=\"0e0\"")
            || pvd.contains("timestep=\"0.0"),
        "{pvd}"
    );
    // A second run into the same folder is refused without --force.
    let o2 = Command::new(bin())
        .args(["run", sc.to_str().unwrap(), "--out", out.to_str().unwrap()])
        .output()
        .unwrap();
    assert_eq!(o2.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o2.stderr).contains("--force"));
    // Real VTK reader, when python3-vtk9 is installed.
    let has_vtk = Command::new("/usr/bin/python3")
        .args(["-c", "import vtk"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false);
    if has_vtk {
        let chk = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/check_vtk.py");
        let o = Command::new("/usr/bin/python3")
            .arg(chk)
            .arg(out.join("series.pvd"))
            .output()
            .unwrap();
        let so = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "VTK check failed: {so}\n{}",
            String::from_utf8_lossy(&o.stderr)
        );
        for name in ["radius", "disp", "f_n", "pair_kind"] {
            assert!(
                so.contains(&format!("\"{name}\"")),
                "VTK lacks {name}: {so}"
            );
        }
    } else {
        eprintln!("skipped: python3-vtk9 not installed, VTK of the run checked only for presence");
    }
    let _ = std::fs::remove_dir_all(&tmp);
}
