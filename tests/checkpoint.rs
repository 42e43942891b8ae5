//! Checkpoints of the direct-shear run. A run killed with SIGKILL at random moments (chosen by
//! the test, printed so a failure can be replayed) and resumed with `--resume` ends with the same
//! bytes in `shear.csv`, every VTK frame and `series.pvd` as an uninterrupted run without
//! checkpoints; damaged, foreign and missing checkpoints are refused with one clear message.
//!
//! The specimen is a micro box (8 × 4 mm, 2 layers, 2 % strain, ~60 bodies): the property under
//! test is exact continuation, which does not depend on size, and the test runs the case ~3 times.

use rand::{Rng, SeedableRng};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const CONFIG: &str = r#"
preset = "mini"
name = "checkpoint-micro"
[box]
diameter = "8 mm"
height = "4 mm"
[specimen]
rubber_fraction = 0.2
layers = 2
[loading]
max_shear_strain = 0.02
compaction_velocity = "2 m/s"
[run]
seed = 3
record_every_strain = 0.002
vtk_frames = 3
"#;

fn bin() -> &'static str {
    env!("CARGO_BIN_EXE_sandrubber")
}

fn scratch(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!(
        "sandrubber-checkpoint-{name}-{}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The output files of a finished run that must match bit for bit (`top` in the run folder,
/// and every VTK frame), with their bytes.
fn outputs(dir: &Path, top: &[&str]) -> Vec<(String, Vec<u8>)> {
    let mut files: Vec<(String, Vec<u8>)> = top
        .iter()
        .map(|n| (n.to_string(), std::fs::read(dir.join(n)).unwrap()))
        .collect();
    let mut vtk: Vec<_> = std::fs::read_dir(dir.join("vtk"))
        .unwrap()
        .flatten()
        .map(|e| e.path())
        .collect();
    vtk.sort();
    for p in vtk {
        let name = format!("vtk/{}", p.file_name().unwrap().to_string_lossy());
        files.push((name, std::fs::read(&p).unwrap()));
    }
    files
}

/// The direct-shear runs of this file use one thread, the scenario runs two: the two tests run
/// at the same time, and the micro specimen (487 spheres) is too small to gain from a second
/// thread (it took 41 s on two against 35 s on one, most of the difference spent waking and
/// parking threads). Results do not depend on the thread count (tests/deposition.rs, shear.rs).
const SHEAR_THREADS: &str = "1";
const SCENARIO_THREADS: &str = "2";

fn run_to_end(args: &[&str], threads: &str) -> std::process::Output {
    Command::new(bin())
        .args(args)
        .args(["--threads", threads])
        .output()
        .unwrap()
}

#[test]
fn killed_runs_resume_bit_identical_to_an_uninterrupted_run() {
    killed_runs_resume(CONFIG, "kill");
}

/// The same under `run.dt_rule = "adaptive"`: each layer's compaction sets its step at every
/// near-list build and goes back to the bound's after the layer, where the preparation's
/// checkpoints are taken; from consolidation on the step is the contacts' of the consolidation's
/// start, carried in the checkpoint. The resumed run must take the uninterrupted run's steps
/// and give its outputs bit for bit.
#[test]
fn killed_runs_resume_bit_identical_under_the_adaptive_step() {
    killed_runs_resume(
        &format!("{CONFIG}dt_rule = \"adaptive\"\n"),
        "kill-adaptive",
    );
}

fn killed_runs_resume(config: &str, name: &str) {
    let root = scratch(name);
    let cfg = root.join("micro.toml");
    std::fs::write(&cfg, config).unwrap();
    let cfg_s = cfg.to_str().unwrap();

    // The uninterrupted run, without checkpoints: saving must not disturb the run either.
    let a = root.join("a");
    let t = Instant::now();
    let out = run_to_end(
        &["shear", cfg_s, "--out", a.to_str().unwrap()],
        SHEAR_THREADS,
    );
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let t_full = t.elapsed().as_secs_f64();
    assert!(!a.join("checkpoint.bin").exists());

    // The interrupted run: killed up to twice at random moments, resumed each time.
    let seed: u64 = std::env::var("SANDRUBBER_KILL_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| {
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap()
                .subsec_nanos() as u64
        });
    eprintln!("kill moments from seed {seed} (replay with SANDRUBBER_KILL_SEED={seed})");
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed);
    let b = root.join("b");
    let b_s = b.to_str().unwrap();
    let mut kills = 0;
    let mut resumes = 0;
    for attempt in 0..20 {
        let resume = b.join("checkpoint.bin").exists();
        let mut cmd = Command::new(bin());
        if resume {
            cmd.args(["shear", "--resume", b_s]);
            resumes += 1;
        } else {
            // Killed before its first checkpoint: the run starts again, as a user would.
            cmd.args([
                "shear",
                cfg_s,
                "--out",
                b_s,
                "--force",
                "--checkpoint-every",
                "400",
            ]);
        }
        let mut child = cmd
            .args(["--threads", SHEAR_THREADS])
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        if kills < 2 {
            // A fresh run is killed after its first checkpoint appeared plus a random delay, a
            // resumed one after a random delay: in the preparation, the consolidation, the
            // shear, or while a checkpoint is being written.
            let delay = rng.gen_range(0.05..0.4) * t_full;
            let mut t0 = Instant::now();
            let mut waiting = !resume;
            let mut finished = None;
            while waiting || t0.elapsed().as_secs_f64() < delay {
                if waiting && b.join("checkpoint.bin").exists() {
                    waiting = false;
                    t0 = Instant::now();
                }
                if let Some(s) = child.try_wait().unwrap() {
                    finished = Some(s);
                    break;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            if finished.is_none() {
                child.kill().unwrap(); // SIGKILL on Unix
                child.wait().unwrap();
                kills += 1;
                eprintln!("attempt {attempt}: killed after {delay:.2} s (resumed: {resume})");
                continue;
            }
        }
        let out = child.wait_with_output().unwrap();
        assert!(
            out.status.success(),
            "attempt {attempt}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        break;
    }
    // A resumed run may finish before its random kill moment (a late first kill leaves little
    // to do), so the second kill is not guaranteed; one kill and its resume always are.
    assert!(kills >= 1, "the run was never interrupted");
    assert!(resumes >= kills, "{kills} kill(s) but {resumes} resume(s)");
    assert!(
        b.join("shear.csv").exists(),
        "the interrupted run never finished"
    );
    assert!(
        !b.join("checkpoint.bin").exists(),
        "a finished run keeps no checkpoint"
    );
    eprintln!("{kills} kills, {resumes} resumes from a checkpoint");
    let top = ["shear.csv", "series.pvd"];
    let (oa, ob) = (outputs(&a, &top), outputs(&b, &top));
    let names_a: Vec<_> = oa.iter().map(|f| &f.0).collect();
    let names_b: Vec<_> = ob.iter().map(|f| &f.0).collect();
    assert_eq!(names_a, names_b, "different sets of output files");
    for ((name, x), (_, y)) in oa.iter().zip(&ob) {
        assert!(
            x == y,
            "{name} differs between the uninterrupted and the resumed run"
        );
    }
    // No temporary file of a killed writer left behind.
    for d in [b.clone(), b.join("vtk")] {
        for e in std::fs::read_dir(&d).unwrap().flatten() {
            let n = e.file_name().to_string_lossy().to_string();
            assert!(
                !n.contains(".tmp-"),
                "stale temporary file {n} in {}",
                d.display()
            );
        }
    }
    let _ = std::fs::remove_dir_all(&root);
}

fn fails_with(args: &[&str], expect: &str) {
    let out = Command::new(bin()).args(args).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!out.status.success(), "{args:?} succeeded");
    assert!(
        err.contains(expect),
        "{args:?}: expected '{expect}' in:\n{err}"
    );
    assert!(!err.contains("panicked"), "{args:?} panicked:\n{err}");
}

#[test]
fn missing_foreign_and_damaged_checkpoints_are_refused() {
    let root = scratch("bad");
    let d = root.to_str().unwrap();
    fails_with(&["shear", "--resume", d], "no checkpoint to resume from");
    let ck = root.join("checkpoint.bin");
    std::fs::write(&ck, b"solid grain\nendsolid grain\n").unwrap();
    fails_with(&["shear", "--resume", d], "not a sandrubber checkpoint");
    std::fs::write(&ck, b"sandrubber checkpoint 99\n{}\n").unwrap();
    fails_with(&["shear", "--resume", d], "checkpoint format 99");
    std::fs::write(&ck, b"sandrubber checkpoint 1\n{not json\n").unwrap();
    fails_with(&["shear", "--resume", d], "header (line 2) is not valid");
    // A real header whose payload was cut short.
    let program = sandrubber::io::checkpoint::program();
    let header = format!(
        r#"{{"kind":"shear","program":"{program}","step":1,"stage":"x","time":0.0,"config":{{}},"payload_bytes":100,"payload_sha256":"00"}}"#
    );
    std::fs::write(&ck, format!("sandrubber checkpoint 1\n{header}\nabc")).unwrap();
    fails_with(&["shear", "--resume", d], "truncated");
    let other = header.replace("\"shear\"", "\"fibre_tension\"");
    std::fs::write(&ck, format!("sandrubber checkpoint 1\n{other}\nabc")).unwrap();
    fails_with(&["shear", "--resume", d], "expected a 'shear' run");
    // A folder with an unfinished run is not overwritten by a new run without --force.
    fails_with(&["shear", "--out", d], "--resume");
    let _ = std::fs::remove_dir_all(&root);
}

/// 400 spheres rained into a box; long enough to be killed mid-way.
const SCENARIO: &str = r#"
materials = "none"
[simulation]
steps = 60000
dt = 8e-6
damping = 0.3
seed = 5
[output]
history_every = 500
vtk_every = 10000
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
tangential = { model = "coulomb", kappa = 1.5, mu = 0.3 }
[[wall]]
name = "bottom"
material = "w"
shape = { kind = "plane", point = [0, 0, 0], normal = [0, 0, 1] }
[[wall]]
name = "x0"
material = "w"
shape = { kind = "plane", point = [0, 0, 0], normal = [1, 0, 0] }
[[wall]]
name = "x1"
material = "w"
shape = { kind = "plane", point = [8e-3, 0, 0], normal = [-1, 0, 0] }
[[wall]]
name = "y0"
material = "w"
shape = { kind = "plane", point = [0, 0, 0], normal = [0, 1, 0] }
[[wall]]
name = "y1"
material = "w"
shape = { kind = "plane", point = [0, 8e-3, 0], normal = [0, -1, 0] }
[[generate]]
kind = "random_spheres"
count = 400
radius_min = 0.4e-3
radius_max = 0.5e-3
material = "g"
region = { min = [0, 0, 0], max = [8e-3, 8e-3, 30e-3] }
"#;

/// The scenario runner (`sandrubber run`): killed once after its first checkpoint and resumed,
/// it ends with the same bytes in `history.csv`, `series.pvd` and every VTK frame.
#[test]
fn a_killed_scenario_run_resumes_bit_identical() {
    let root = scratch("run");
    let file = root.join("rain.toml");
    std::fs::write(&file, SCENARIO).unwrap();
    let f = file.to_str().unwrap();
    let a = root.join("a");
    let out = run_to_end(&["run", f, "--out", a.to_str().unwrap()], SCENARIO_THREADS);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let b = root.join("b");
    let b_s = b.to_str().unwrap();
    let mut child = Command::new(bin())
        .args([
            "run",
            f,
            "--out",
            b_s,
            "--checkpoint-every",
            "3000",
            "--threads",
            SCENARIO_THREADS,
        ])
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let t0 = Instant::now();
    while !b.join("checkpoint.bin").exists() {
        assert!(
            child.try_wait().unwrap().is_none(),
            "finished before its first checkpoint"
        );
        assert!(t0.elapsed().as_secs() < 600, "no checkpoint appeared");
        std::thread::sleep(Duration::from_millis(10));
    }
    // A little later: past the first checkpoint, before the end (the run takes several seconds).
    std::thread::sleep(Duration::from_millis(300));
    let killed = child.try_wait().unwrap().is_none();
    child.kill().ok();
    child.wait().unwrap();
    assert!(killed, "the run ended before it could be killed");
    let out = run_to_end(&["run", "--resume", b_s], SCENARIO_THREADS);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(!b.join("checkpoint.bin").exists());
    let top = ["history.csv", "series.pvd"];
    let (fa, fb) = (outputs(&a, &top), outputs(&b, &top));
    assert_eq!(
        fa.iter().map(|x| &x.0).collect::<Vec<_>>(),
        fb.iter().map(|x| &x.0).collect::<Vec<_>>()
    );
    for ((n, x), (_, y)) in fa.iter().zip(&fb) {
        assert!(
            x == y,
            "{n} differs between the uninterrupted and the resumed run"
        );
    }
    let _ = std::fs::remove_dir_all(&root);
}
