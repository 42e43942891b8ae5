//! Running YADE and LIGGGHTS on an exported state, in a scratch folder (both write logs into
//! their working directory), and the provenance of what they produced.
//!
//! The scripts are compiled into the binary from `yade_scripts/` (so a moved binary still runs the
//! scripts it was built with; their sha256 goes into the provenance). YADE runs as
//! `yade -n -x <case>.py state.json`; LIGGGHTS as `liggghts -in <case>.in -log liggghts.log`, with
//! `init.data` and `params.in` written here from our world ([`liggghts_inputs`]).

use super::cases::{Case, Code};
use super::history::History;
use super::probe::sync_velocities;
use super::sha256::hex_digest;
use super::HarnessError;
use crate::engine::wall::WallShape;
use crate::engine::world::World;
use crate::engine::Vec3;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The YADE scripts, by file name.
pub const YADE_SCRIPTS: &[(&str, &str)] = &[
    (
        "sandrubber_yade.py",
        include_str!("../../yade_scripts/sandrubber_yade.py"),
    ),
    (
        "normal_impact.py",
        include_str!("../../yade_scripts/normal_impact.py"),
    ),
    (
        "oblique_impact.py",
        include_str!("../../yade_scripts/oblique_impact.py"),
    ),
    (
        "slide_roll.py",
        include_str!("../../yade_scripts/slide_roll.py"),
    ),
    (
        "settle_damped.py",
        include_str!("../../yade_scripts/settle_damped.py"),
    ),
    (
        "clump_drop.py",
        include_str!("../../yade_scripts/clump_drop.py"),
    ),
    (
        "clump_collision.py",
        include_str!("../../yade_scripts/clump_collision.py"),
    ),
    ("deposit.py", include_str!("../../yade_scripts/deposit.py")),
    ("bench.py", include_str!("../../yade_scripts/bench.py")),
    (
        "clump_deposit.py",
        include_str!("../../yade_scripts/clump_deposit.py"),
    ),
    (
        "fibre_tension.py",
        include_str!("../../yade_scripts/fibre_tension.py"),
    ),
    (
        "fibre_cantilever.py",
        include_str!("../../yade_scripts/fibre_cantilever.py"),
    ),
    (
        "fibre_twist.py",
        include_str!("../../yade_scripts/fibre_twist.py"),
    ),
    (
        "mini_shear.py",
        include_str!("../../yade_scripts/mini_shear.py"),
    ),
    (
        "mini_shear_rolling.py",
        include_str!("../../yade_scripts/mini_shear_rolling.py"),
    ),
];

/// The LIGGGHTS inputs, by file name.
pub const LIGGGHTS_INPUTS: &[(&str, &str)] = &[
    (
        "normal_impact.in",
        include_str!("../../yade_scripts/liggghts/normal_impact.in"),
    ),
    (
        "oblique_impact.in",
        include_str!("../../yade_scripts/liggghts/oblique_impact.in"),
    ),
    (
        "slide_roll.in",
        include_str!("../../yade_scripts/liggghts/slide_roll.in"),
    ),
    (
        "bench.in",
        include_str!("../../yade_scripts/liggghts/bench.in"),
    ),
];

/// Where a reference history came from (`provenance.json`, one entry per code).
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct Provenance {
    /// Program and version as the program prints it (`yade --version`, LIGGGHTS' banner).
    pub program: String,
    /// Script path in the repository.
    pub script: String,
    pub script_sha256: String,
    /// The common module the script imports and its sha256 (YADE: `sandrubber_yade.py`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub module: Option<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub module_sha256: Option<String>,
    /// Command line, run in a scratch folder holding `state.json` (and the LIGGGHTS inputs).
    pub command: String,
    /// sha256 of the `state.json` the run started from.
    pub state_sha256: String,
    /// UTC date of the run.
    pub date: String,
    pub seed: u64,
}

/// A finished external run.
#[derive(Debug, Clone)]
pub struct LiveRun {
    pub history: History,
    pub provenance: Provenance,
    /// Log lines worth showing (the script's own `sandrubber_yade:` lines, LIGGGHTS' banner).
    pub summary: Vec<String>,
}

/// Whether `program` can be started (`--version`/`-h` exits).
pub fn available(code: Code) -> bool {
    version(code).is_ok()
}

/// The version line a program prints: `yade --version` → `Yade version: 2023.02a`; LIGGGHTS'
/// banner (`liggghts -h`) → `LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, …)`.
pub fn version(code: Code) -> Result<String, HarnessError> {
    let scratch = Scratch::new("version")?;
    let out = match code {
        Code::Yade => Command::new("yade")
            .arg("--version")
            .current_dir(&scratch.0)
            .output(),
        Code::Liggghts => Command::new("liggghts")
            .arg("-h")
            .current_dir(&scratch.0)
            .output(),
    }
    .map_err(|e| HarnessError::External {
        program: code.program().into(),
        message: format!("cannot start it: {e} (is it installed and on the PATH?)"),
        log: None,
    })?;
    let text =
        String::from_utf8_lossy(&out.stdout).to_string() + &String::from_utf8_lossy(&out.stderr);
    let key = match code {
        Code::Yade => "Yade version",
        Code::Liggghts => "LIGGGHTS (Version",
    };
    text.lines()
        .find(|l| l.contains(key))
        .map(|l| l.trim().to_string())
        .ok_or_else(|| HarnessError::External {
            program: code.program().into(),
            message: format!("no version line in its output: {}", text.trim()),
            log: None,
        })
}

/// A scratch folder under the system temp dir, removed when dropped.
struct Scratch(PathBuf);

impl Scratch {
    fn new(tag: &str) -> Result<Self, HarnessError> {
        use std::sync::atomic::{AtomicU64, Ordering};
        static N: AtomicU64 = AtomicU64::new(0);
        let p = std::env::temp_dir().join(format!(
            "sandrubber-crosscheck-{}-{tag}-{}",
            std::process::id(),
            N.fetch_add(1, Ordering::SeqCst)
        ));
        let _ = std::fs::remove_dir_all(&p);
        std::fs::create_dir_all(&p).map_err(|source| HarnessError::Write {
            path: p.clone(),
            source,
        })?;
        Ok(Scratch(p))
    }
}

impl Drop for Scratch {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.0);
    }
}

fn write(path: &Path, text: &str) -> Result<(), HarnessError> {
    std::fs::write(path, text).map_err(|source| HarnessError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// Copies `from` (file or folder) to `to`, replacing it.
fn copy_tree(from: &Path, to: &Path) -> Result<(), HarnessError> {
    let werr = |p: &Path| {
        let p = p.to_path_buf();
        move |source| HarnessError::Write { path: p, source }
    };
    if from.is_dir() {
        std::fs::create_dir_all(to).map_err(werr(to))?;
        let entries = std::fs::read_dir(from).map_err(|source| HarnessError::Read {
            path: from.to_path_buf(),
            source,
        })?;
        for e in entries.flatten() {
            copy_tree(&e.path(), &to.join(e.file_name()))?;
        }
    } else if from.is_file() {
        std::fs::copy(from, to).map_err(werr(to))?;
    }
    Ok(())
}

fn script_text(code: Code, name: &str) -> Result<&'static str, HarnessError> {
    let table = match code {
        Code::Yade => YADE_SCRIPTS,
        Code::Liggghts => LIGGGHTS_INPUTS,
    };
    table
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .ok_or_else(|| HarnessError::External {
            program: code.program().into(),
            message: format!("no script '{name}' is compiled in"),
            log: None,
        })
}

/// The repository path of a script.
pub fn script_path(code: Code, name: &str) -> String {
    match code {
        Code::Yade => format!("yade_scripts/{name}"),
        Code::Liggghts => format!("yade_scripts/liggghts/{name}"),
    }
}

/// Runs `code` on `state_json` (the exported state of `world`) for `case`; keeps its log, history
/// and (YADE) VTK series in `keep`.
#[allow(clippy::too_many_arguments)]
pub fn run(
    code: Code,
    case: &Case,
    seed: u64,
    world: &World,
    state_json: &str,
    steps: u64,
    every: u64,
    keep: &Path,
) -> Result<LiveRun, HarnessError> {
    let reference = case.reference(code).ok_or_else(|| HarnessError::External {
        program: code.program().into(),
        message: format!("case '{}' has no {} reference", case.id, code.name()),
        log: None,
    })?;
    run_script(
        code,
        case,
        reference.script,
        &[],
        seed,
        world,
        state_json,
        steps,
        every,
        keep,
    )
}

/// [`run`] with another compiled-in `script` of the case's code, given `args` after `state.json`
/// on its command line (YADE only; e.g. `mini_shear_rolling.py state.json 0.3`).
#[allow(clippy::too_many_arguments)]
pub fn run_script(
    code: Code,
    case: &Case,
    script: &str,
    args: &[String],
    seed: u64,
    world: &World,
    state_json: &str,
    steps: u64,
    every: u64,
    keep: &Path,
) -> Result<LiveRun, HarnessError> {
    let program = version(code)?;
    let scratch = Scratch::new(case.id)?;
    let dir = &scratch.0;
    write(&dir.join("state.json"), state_json)?;
    let text = script_text(code, script)?;
    let (mut cmd, command) = match code {
        Code::Yade => {
            for (n, t) in YADE_SCRIPTS {
                write(&dir.join(n), t)?;
            }
            let mut c = Command::new("yade");
            c.args(["-n", "-x", script, "state.json"]).args(args);
            let tail: String = args.iter().map(|a| format!(" {a}")).collect();
            (c, format!("yade -n -x {script} state.json{tail}"))
        }
        Code::Liggghts => {
            write(&dir.join(script), text)?;
            let (data, params) = liggghts_inputs(world, case, steps, every)?;
            write(&dir.join("init.data"), &data)?;
            write(&dir.join("params.in"), &params)?;
            let mut c = Command::new("liggghts");
            c.args(["-in", script, "-log", "liggghts.log"]);
            (c, format!("liggghts -in {script} -log liggghts.log"))
        }
    };
    let out = run_with_timeout(cmd.current_dir(dir).env("OMP_NUM_THREADS", "1"), dir, code)?;
    std::fs::create_dir_all(keep).map_err(|source| HarnessError::Write {
        path: keep.to_path_buf(),
        source,
    })?;
    let log_path = keep.join(format!("{}.log", code.key()));
    let log = format!(
        "$ {command}\n--- stdout ---\n{}\n--- stderr ---\n{}{}",
        out.stdout,
        out.stderr,
        if out.timed_out {
            format!("\n--- killed after {} s ---\n", TIMEOUT.as_secs())
        } else {
            String::new()
        }
    );
    write(&log_path, &log)?;
    for f in [
        "state.json",
        "yade_checks.json",
        "series.pvd",
        "vtk",
        "liggghts.log",
        "init.data",
        "params.in",
    ] {
        copy_tree(&dir.join(f), &keep.join(f))?;
    }
    let hist_name = code.history_file();
    copy_tree(&dir.join(&hist_name), &keep.join(&hist_name))?;
    if out.timed_out || !out.status.success() {
        return Err(HarnessError::External {
            program: code.program().into(),
            message: if out.timed_out {
                format!("`{command}` did not finish within {} s", TIMEOUT.as_secs())
            } else {
                format!("`{command}` failed ({})", out.status)
            },
            log: Some(log_path),
        });
    }
    let history = History::read_csv(&dir.join(&hist_name)).map_err(|e| HarnessError::External {
        program: code.program().into(),
        message: format!("no usable {hist_name}: {e}"),
        log: Some(log_path.clone()),
    })?;
    let summary = out
        .stdout
        .lines()
        .filter(|l| l.starts_with("sandrubber_yade:"))
        .map(str::to_string)
        .collect();
    Ok(LiveRun {
        history,
        provenance: Provenance {
            program,
            script: script_path(code, script),
            script_sha256: hex_digest(text.as_bytes()),
            module: (code == Code::Yade).then(|| script_path(code, YADE_SCRIPTS[0].0)),
            module_sha256: (code == Code::Yade).then(|| hex_digest(YADE_SCRIPTS[0].1.as_bytes())),
            command,
            state_sha256: hex_digest(state_json.as_bytes()),
            date: crate::driver::now_utc(),
            seed,
        },
        summary,
    })
}

/// Runs `program args…` in a scratch folder holding `files` (name, text) and the YADE scripts
/// (so `bench.py` can import `sandrubber_yade.py`), with `env` set, killed after [`TIMEOUT`].
/// Returns `(stdout, stderr)`, or an error carrying both when it failed.
pub fn run_scratch(
    code: Code,
    program: &str,
    args: &[&str],
    files: &[(&str, &str)],
    env: &[(&str, String)],
) -> Result<(String, String), HarnessError> {
    let scratch = Scratch::new("bench")?;
    let dir = &scratch.0;
    for (n, t) in YADE_SCRIPTS.iter().chain(files) {
        write(&dir.join(n), t)?;
    }
    let mut cmd = Command::new(program);
    cmd.args(args).current_dir(dir).env("OMP_NUM_THREADS", "1");
    for (k, v) in env {
        cmd.env(k, v);
    }
    let out = run_with_timeout(&mut cmd, dir, code)?;
    if out.timed_out || !out.status.success() {
        let tail = |t: &str| {
            t.lines()
                .rev()
                .take(12)
                .collect::<Vec<_>>()
                .into_iter()
                .rev()
                .collect::<Vec<_>>()
                .join("\n")
        };
        return Err(HarnessError::External {
            program: code.program().into(),
            message: format!(
                "`{program} {}` {}; stdout ends:\n{}\nstderr ends:\n{}",
                args.join(" "),
                if out.timed_out {
                    "timed out".to_string()
                } else {
                    format!("failed ({})", out.status)
                },
                tail(&out.stdout),
                tail(&out.stderr)
            ),
            log: None,
        });
    }
    Ok((out.stdout, out.stderr))
}

/// Longest a reference run may take (the deposition takes ~25 s per seed).
pub const TIMEOUT: std::time::Duration = std::time::Duration::from_secs(1200);

struct Finished {
    status: std::process::ExitStatus,
    stdout: String,
    stderr: String,
    timed_out: bool,
}

/// Runs `cmd` with its output in files of `dir` (no pipe to fill up), killed after [`TIMEOUT`].
fn run_with_timeout(cmd: &mut Command, dir: &Path, code: Code) -> Result<Finished, HarnessError> {
    let start_err = |e: std::io::Error| HarnessError::External {
        program: code.program().into(),
        message: format!("cannot start it: {e} (is it installed and on the PATH?)"),
        log: None,
    };
    let (po, pe) = (dir.join(".stdout"), dir.join(".stderr"));
    let file = |p: &Path| {
        std::fs::File::create(p).map_err(|source| HarnessError::Write {
            path: p.to_path_buf(),
            source,
        })
    };
    let mut child = cmd
        .stdin(std::process::Stdio::null())
        .stdout(file(&po)?)
        .stderr(file(&pe)?)
        .spawn()
        .map_err(start_err)?;
    let t0 = std::time::Instant::now();
    let (status, timed_out) = loop {
        match child.try_wait() {
            Ok(Some(st)) => break (st, false),
            Ok(None) if t0.elapsed() > TIMEOUT => {
                let _ = child.kill();
                break (child.wait().map_err(start_err)?, true);
            }
            Ok(None) => std::thread::sleep(std::time::Duration::from_millis(20)),
            Err(e) => return Err(start_err(e)),
        }
    };
    let read =
        |p: &Path| String::from_utf8_lossy(&std::fs::read(p).unwrap_or_default()).to_string();
    Ok(Finished {
        status,
        stdout: read(&po),
        stderr: read(&pe),
        timed_out,
    })
}

/// Initial velocities for LIGGGHTS, per body (free spheres): `v(−½) + dt·a(0) − ½dt·a_L(0)`, so
/// that LIGGGHTS' first half-kick `v(½) = v(0) + ½dt·a_L(0)` lands on our `v(½)`.
///
/// `a_L(0)` is the acceleration LIGGGHTS computes in its set-up force evaluation, which does not
/// update the tangential history (`if (update->setupflag) shearupdate = 0`, `pair_gran.cpp`,
/// `fix_wall_gran.cpp`): a contact that already exists at step 0 exerts no tangential force
/// there. With `F_t`, `T_t` our step-0 tangential forces and their moments, and no damping,
/// `v(0) = v_sync + ½dt·F_t/m`, `ω(0) = ω_sync + ½dt·T_t/I` (`v_sync = v(−½) + ½dt·a(0)`). From
/// step 1 on, a contact sliding at the Coulomb cap (as in case 2b) has the same tangential force
/// in both codes whatever its spring held before; without contacts at step 0 (cases 1, 2a) this
/// is just `v_sync`.
pub fn liggghts_start_velocities(world: &World) -> (Vec<Vec3>, Vec<Vec3>) {
    let mut w0 = world.clone();
    w0.compute_forces();
    let (mut v, mut om) = sync_velocities(&w0);
    let sp = &w0.state.spheres;
    let bd = &w0.state.bodies;
    let half = 0.5 * w0.params.dt;
    let mut add = |s: usize, f: Vec3, point: Vec3| {
        let b = sp.body[s] as usize;
        let t = (point - sp.pos[s]).cross(&f);
        v[b] += f * (half / bd.mass[b]);
        om[b] += t.component_div(&bd.inertia[b]) * half;
    };
    for (k, (&(i, j), h)) in w0.contacts.pairs.iter().zip(&w0.contacts.hist).enumerate() {
        if w0.contacts.touching(k) {
            let point = w0.sphere_contact_point(i as usize, j as usize);
            add(i as usize, -h.shear, point);
            add(j as usize, h.shear, point);
        }
    }
    for (k, (&(s, w), h)) in w0
        .wall_contacts
        .pairs
        .iter()
        .zip(&w0.wall_contacts.hist)
        .enumerate()
    {
        if w0.wall_contacts.touching(k) {
            if let Some(point) = w0.wall_contact_point(s as usize, w as usize) {
                add(s as usize, -h.shear, point);
            }
        }
    }
    (v, om)
}

/// Atom types of a LIGGGHTS run of `world` and the `hooke/stiffness` tables per type pair.
///
/// Atom type 1 + k is our k-th material in order of first use, spheres first, then walls. `kn`,
/// `kt`, `μ` per type pair are our laws resolved at the radii present, so every material must have
/// a single radius (`hooke/stiffness` has one `kn` per type pair). Only free spheres and planes.
#[derive(Debug, Clone)]
pub struct LiggghtsTypes {
    /// Our material of each atom type (type `k + 1`).
    pub types: Vec<u16>,
    pub kn: Vec<f64>,
    pub kt: Vec<f64>,
    pub mu: Vec<f64>,
}

impl LiggghtsTypes {
    /// The atom type (from 1) of our material `m`.
    pub fn of(&self, m: u16) -> usize {
        self.types.iter().position(|&x| x == m).expect("listed") + 1
    }

    /// Builds the types and tables, or says why `world` cannot be expressed.
    pub fn new(world: &World) -> Result<Self, String> {
        let st = &world.state;
        if st.bodies.len() != st.spheres.len() {
            return Err("clumps are not mapped onto LIGGGHTS here".into());
        }
        let mut types: Vec<u16> = Vec::new();
        for &m in st
            .spheres
            .material
            .iter()
            .chain(world.walls.iter().map(|w| &w.material))
        {
            if !types.contains(&m) {
                types.push(m);
            }
        }
        let radius_of = |m: u16| -> Result<Option<f64>, String> {
            let mut rs = st
                .spheres
                .radius
                .iter()
                .zip(&st.spheres.material)
                .filter(|(_, &mm)| mm == m)
                .map(|(&r, _)| r);
            match rs.next() {
                None => Ok(None),
                Some(r) if rs.all(|x| x == r) => Ok(Some(r)),
                Some(_) => Err(format!(
                    "material '{}' has several radii; hooke/stiffness needs one kn per type pair",
                    world.materials.names[m as usize]
                )),
            }
        };
        let radii = types
            .iter()
            .map(|&m| radius_of(m))
            .collect::<Result<Vec<_>, _>>()?;
        let n = types.len();
        let (mut kn, mut kt, mut mu) = (vec![0.0; n * n], vec![0.0; n * n], vec![0.0; n * n]);
        for i in 0..n {
            for j in 0..n {
                let (a, b) = (types[i], types[j]);
                let Some(law) = world.materials.law(a, b) else {
                    continue;
                };
                let p = match (radii[i], radii[j]) {
                    (Some(r1), Some(r2)) => law.birth(r1, Some(r2)),
                    (Some(r), None) | (None, Some(r)) => law.birth(r, None),
                    (None, None) => continue,
                };
                kn[i * n + j] = p.kn;
                kt[i * n + j] = p.ks;
                mu[i * n + j] = p.mu;
            }
        }
        for w in &world.walls {
            if !matches!(w.shape, WallShape::Plane { .. }) {
                return Err(format!("wall '{}' is not a plane", w.name));
            }
        }
        Ok(LiggghtsTypes { types, kn, kt, mu })
    }
}

/// A LIGGGHTS data file (`read_data`) of `world`'s spheres: header line `title`, the box
/// `lo`–`hi`, atoms (diameter, density, position) and per-body velocities `v`, `om`.
pub fn liggghts_data(
    world: &World,
    types: &LiggghtsTypes,
    title: &str,
    (lo, hi): (Vec3, Vec3),
    v: &[Vec3],
    om: &[Vec3],
) -> String {
    use std::fmt::Write;
    let sp = &world.state.spheres;
    let mut data = format!(
        "{title}\n\n{} atoms\n{} atom types\n\n",
        sp.len(),
        types.types.len()
    );
    for (k, ax) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(data, "{:e} {:e} {ax}lo {ax}hi", lo[k], hi[k]);
    }
    data += "\nAtoms\n\n";
    for s in 0..sp.len() {
        let m = sp.material[s];
        let p = sp.pos[s];
        let _ = writeln!(
            data,
            "{} {} {:e} {:e} {:e} {:e} {:e}",
            s + 1,
            types.of(m),
            2.0 * sp.radius[s],
            world.materials.density[m as usize],
            p.x,
            p.y,
            p.z
        );
    }
    data += "\nVelocities\n\n";
    for s in 0..sp.len() {
        let b = sp.body[s] as usize;
        let _ = writeln!(
            data,
            "{} {:e} {:e} {:e} {:e} {:e} {:e}",
            s + 1,
            v[b].x,
            v[b].y,
            v[b].z,
            om[b].x,
            om[b].y,
            om[b].z
        );
    }
    data
}

/// `init.data` and `params.in` for LIGGGHTS from `world` (before its first step).
///
/// Atom `i + 1` is our sphere `i`; types and tables as [`LiggghtsTypes`]. Velocities are
/// full-step values, see [`liggghts_start_velocities`]. Only free spheres, no damping.
pub fn liggghts_inputs(
    world: &World,
    case: &Case,
    steps: u64,
    every: u64,
) -> Result<(String, String), HarnessError> {
    let unmapped = |m: String| HarnessError::Unmapped {
        case: case.id.to_string(),
        code: Code::Liggghts,
        message: m,
    };
    let st = &world.state;
    let tables = LiggghtsTypes::new(world).map_err(unmapped)?;
    if world.params.damping != 0.0 {
        return Err(unmapped(
            "LIGGGHTS' nve/sphere has no local (Cundall) damping".into(),
        ));
    }
    let n = tables.types.len();
    let (kn, kt, mu) = (&tables.kn, &tables.kt, &tables.mu);
    let (v, om) = liggghts_start_velocities(world);
    let sp = &st.spheres;
    let (mut lo, mut hi) = (sp.pos[0], sp.pos[0]);
    for (p, r) in sp.pos.iter().zip(&sp.radius) {
        lo = lo.inf(&p.add_scalar(-r));
        hi = hi.sup(&p.add_scalar(*r));
    }
    for w in &world.walls {
        if let WallShape::Plane { point, .. } = &w.shape {
            lo = lo.inf(point);
            hi = hi.sup(point);
        }
    }
    let pad = 10.0 * (hi - lo).norm().max(1e-3);
    let data = liggghts_data(
        world,
        &tables,
        &format!(
            "LIGGGHTS data file written by sandrubber crosscheck (case {})",
            case.id
        ),
        (lo.add_scalar(-pad), hi.add_scalar(pad)),
        &v,
        &om,
    );
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    // LIGGGHTS prints after each step, we record before it: it runs steps − 1 steps to end on
    // the same last step.
    let mut params = format!(
        "# written by sandrubber crosscheck (case {})\nvariable dt string {:e}\nvariable nsteps string {}\nvariable every string {every}\nvariable ntypes string {n}\n\
         variable kn string \"{}\"\nvariable kt string \"{}\"\nvariable mu string \"{}\"\nvariable zero string \"{}\"\n",
        case.id,
        world.params.dt,
        steps.saturating_sub(1),
        list(kn),
        list(kt),
        list(mu),
        list(&vec![0.0; n * n]),
    );
    for s in 0..sp.len() {
        let p = sp.pos[s];
        params += &format!(
            "variable r{i} string {:e}\nvariable x0{i} string {:e}\nvariable y0{i} string {:e}\nvariable z0{i} string {:e}\n",
            sp.radius[s],
            p.x,
            p.y,
            p.z,
            i = s + 1
        );
    }
    Ok((data, params))
}
