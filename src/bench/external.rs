//! LIGGGHTS and YADE on the bench's own states, through the harness (`src/harness/external.rs`
//! runs them in a scratch folder; `src/harness/state.rs` exports the state for YADE;
//! [`crate::harness::external::LiggghtsTypes`] and [`crate::harness::external::liggghts_data`]
//! write the LIGGGHTS data file). Inputs: `yade_scripts/bench.py`, `yade_scripts/liggghts/bench.in`.

use crate::engine::wall::WallShape;
use crate::engine::world::World;
use crate::engine::Vec3;
use crate::harness::cases::Code;
use crate::harness::external::{self as ext, LiggghtsTypes};
use std::fmt::Write;

/// One timed run of another code.
#[derive(Debug, Clone)]
pub struct ExternalTiming {
    pub seconds: f64,
    pub steps: u64,
    pub spheres: usize,
    /// Candidate pairs (neighbours, interactions) per sphere, as the code counts them.
    pub candidates_per_sphere: Option<f64>,
    /// Touching contacts per sphere (YADE's real interactions; LIGGGHTS does not print it).
    pub contacts_per_sphere: Option<f64>,
}

impl ExternalTiming {
    pub fn rate(&self) -> f64 {
        self.spheres as f64 * self.steps as f64 / self.seconds.max(1e-12)
    }
}

/// Whether `mpirun` can be started.
pub fn mpirun_available() -> bool {
    std::process::Command::new("mpirun")
        .arg("--version")
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

fn last_number_after(text: &str, key: &str) -> Option<f64> {
    text.lines()
        .rev()
        .find_map(|l| l.find(key).map(|k| &l[k + key.len()..]))
        .and_then(|rest| rest.split_whitespace().next())
        .and_then(|t| t.parse().ok())
}

/// LIGGGHTS on `world`: `warm` untimed steps, then `steps` timed ones, on `np` MPI processes
/// (`np = 1` without mpirun). Walls must be axis-aligned planes.
pub fn liggghts(world: &World, steps: u64, warm: u64, np: usize) -> Result<ExternalTiming, String> {
    if !world.bonds.pairs.is_empty() {
        return Err("LIGGGHTS-PUBLIC 3.8.0 has no bonded-sphere model for the fibres".into());
    }
    let types = LiggghtsTypes::new(world)?;
    let sp = &world.state.spheres;
    let (mut lo, mut hi) = (sp.pos[0], sp.pos[0]);
    for (p, r) in sp.pos.iter().zip(&sp.radius) {
        lo = lo.inf(&p.add_scalar(-r));
        hi = hi.sup(&p.add_scalar(*r));
    }
    let mut walls = String::new();
    for (k, w) in world.walls.iter().enumerate() {
        let WallShape::Plane { point, normal } = &w.shape else {
            return Err(format!("wall '{}' is not a plane", w.name));
        };
        let axis = (0..3)
            .find(|&a| normal[a].abs() == 1.0)
            .ok_or_else(|| format!("wall '{}' is not axis-aligned", w.name))?;
        lo = lo.inf(point);
        hi = hi.sup(point);
        let _ = writeln!(
            walls,
            "fix w{k} all wall/gran model hooke/stiffness tangential history primitive type {} {}plane {:e}",
            types.of(w.material),
            ["x", "y", "z"][axis],
            point[axis]
        );
    }
    let pad = 2.0 * sp.radius.iter().fold(0.0f64, |a, &r| a.max(r));
    let b = &world.state.bodies;
    let data = ext::liggghts_data(
        world,
        &types,
        "LIGGGHTS data file written by sandrubber bench",
        (lo.add_scalar(-pad), hi.add_scalar(pad)),
        &b.vel,
        &b.omega,
    );
    let list = |v: &[f64]| {
        v.iter()
            .map(|x| format!("{x:e}"))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let g = world.params.gravity;
    let gn = g.norm();
    let gdir = if gn > 0.0 { g / gn } else { -Vec3::z() };
    let n = types.types.len();
    let params = format!(
        "# written by sandrubber bench\nvariable dt string {:e}\nvariable nwarm string {warm}\nvariable nsteps string {steps}\n\
         variable skin string {:e}\nvariable ntypes string {n}\nvariable kn string \"{}\"\nvariable kt string \"{}\"\n\
         variable mu string \"{}\"\nvariable zero string \"{}\"\nvariable g string {:e}\nvariable gx string {:e}\n\
         variable gy string {:e}\nvariable gz string {:e}\n",
        world.params.dt,
        world.params.skin,
        list(&types.kn),
        list(&types.kt),
        list(&types.mu),
        list(&vec![0.0; n * n]),
        gn,
        gdir.x,
        gdir.y,
        gdir.z
    );
    let script = ext::LIGGGHTS_INPUTS
        .iter()
        .find(|(k, _)| *k == "bench.in")
        .map(|(_, t)| *t)
        .ok_or("bench.in is not compiled in")?;
    let files = [
        ("bench.in", script),
        ("init.data", data.as_str()),
        ("params.in", params.as_str()),
        ("walls.in", walls.as_str()),
    ];
    let nps = np.to_string();
    let (program, args): (&str, Vec<&str>) = if np == 1 {
        ("liggghts", vec!["-in", "bench.in", "-log", "liggghts.log"])
    } else {
        (
            "mpirun",
            vec![
                "-np",
                &nps,
                "--oversubscribe",
                "liggghts",
                "-in",
                "bench.in",
                "-log",
                "liggghts.log",
            ],
        )
    };
    let env = [
        ("OMPI_ALLOW_RUN_AS_ROOT", "1".to_string()),
        ("OMPI_ALLOW_RUN_AS_ROOT_CONFIRM", "1".to_string()),
    ];
    let (out, _) = ext::run_scratch(Code::Liggghts, program, &args, &files, &env)
        .map_err(|e| e.to_string())?;
    let seconds = last_number_after(&out, "Loop time of ")
        .ok_or("no 'Loop time' line in LIGGGHTS' output")?;
    let atoms = last_number_after(&out, "steps with ").unwrap_or(sp.len() as f64);
    if atoms as usize != sp.len() {
        return Err(format!(
            "LIGGGHTS ended with {atoms} atoms, {} were given (atoms lost)",
            sp.len()
        ));
    }
    Ok(ExternalTiming {
        seconds,
        steps,
        spheres: sp.len(),
        candidates_per_sphere: last_number_after(&out, "Ave neighs/atom = "),
        contacts_per_sphere: None,
    })
}

/// YADE on `world` (exported as for the cross-checks) with `-j threads`: `warm` untimed steps, then
/// `steps` timed ones. The collider's sweep distance is set to half our skin.
pub fn yade(
    world: &World,
    key: char,
    steps: u64,
    warm: u64,
    threads: usize,
) -> Result<ExternalTiming, String> {
    let st = crate::harness::state::export(
        world,
        &format!("bench_{key}"),
        &format!("sandrubber bench scenario {key}"),
        0,
        steps,
        steps.max(1),
        0,
        &[],
    );
    if st.yade.is_none() {
        return Err(st
            .yade_unmapped
            .unwrap_or_else(|| "not mapped onto YADE".into()));
    }
    let json = st.to_json();
    let j = format!("-j{threads}");
    let files = [("state.json", json.as_str())];
    let env = [
        ("SANDRUBBER_SKIN", format!("{:e}", world.params.skin)),
        ("SANDRUBBER_WARMUP", warm.to_string()),
    ];
    let (out, _) = ext::run_scratch(
        Code::Yade,
        "yade",
        &[&j, "-n", "-x", "bench.py", "state.json"],
        &files,
        &env,
    )
    .map_err(|e| e.to_string())?;
    let line = out
        .lines()
        .find(|l| l.starts_with("sandrubber_bench:"))
        .ok_or("no 'sandrubber_bench:' line in YADE's output")?;
    let field = |k: &str| -> Option<f64> {
        let mut it = line.split_whitespace();
        it.find(|w| *w == k)?;
        it.next()?.parse().ok()
    };
    let spheres = field("spheres").ok_or("bad sandrubber_bench line")? as usize;
    Ok(ExternalTiming {
        seconds: field("seconds").ok_or("bad sandrubber_bench line")?,
        steps,
        spheres,
        candidates_per_sphere: field("interactions").map(|x| x / spheres as f64),
        contacts_per_sphere: field("real").map(|x| x / spheres as f64),
    })
}
