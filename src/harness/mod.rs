//! Cross-code verification: the same initial state run by our engine, YADE 2023.02a and
//! LIGGGHTS-PUBLIC 3.8.0, histories compared quantity by quantity.
//!
//! A case ([`cases`]) is a scenario TOML text built into a [`World`] by
//! [`crate::io::config::from_str`]; its initial state is exported as `state.json` ([`state`],
//! with the YADE parameters of [`yade_map`]); each code records the case's probes ([`probe`]) into
//! a history CSV of the same columns ([`history`]); [`compare`] reduces each quantity to a max and
//! RMS relative difference, against a stated tolerance. References are committed under
//! `reference/<case>/` (`<code>_history.csv`, `provenance.json`; `reference/README.md` documents
//! every case and tolerance); `--live` reruns the reference codes ([`external`]) in scratch
//! folders, and also reports how far the live result drifted from the committed one.
//!
//! Output folder layout (`--out DIR`): `DIR/summary.txt`; per case `DIR/<case>/` with
//! `state.json`, `ours_history.csv`, `ours/series.pvd` + `ours/vtk/` (our run, physical time),
//! `yade/` (live: `yade.log`, `yade_history.csv`, `series.pvd` + `vtk/`), `liggghts/`,
//! `plots/<quantity>.png` and `<quantity>_diff.png`, `summary.txt`. Ensemble cases put the
//! per-seed files under `DIR/<case>/seed_<n>/`.

pub mod cases;
pub mod compare;
pub mod external;
pub mod history;
pub mod probe;
pub mod report;
pub mod sha256;
pub mod shear_case;
pub mod state;
pub mod yade_map;
pub mod yade_measurement;

use crate::engine::world::World;
use crate::io::config::{self, ConfigError};
use crate::io::output::{self, OutputError};
use crate::io::vtk::PvdSeries;
use cases::{Case, Check, Code, Kind};
use compare::Row;
use external::Provenance;
use history::History;
use probe::Recorder;
use std::path::{Path, PathBuf};

/// Errors of the harness. Every message names the file or program concerned.
#[derive(Debug, thiserror::Error)]
pub enum HarnessError {
    #[error("unknown case '{name}' (known: {known})")]
    UnknownCase { name: String, known: String },
    #[error("case '{case}': preparing the specimen failed: {message}")]
    Prepare { case: String, message: String },
    #[error("the scenario of case '{case}' is invalid: {source}")]
    Scenario {
        case: String,
        #[source]
        source: ConfigError,
    },
    #[error("missing file '{}'", path.display())]
    MissingFile { path: PathBuf },
    #[error("missing reference file '{}' for case '{case}' ({code}): run `sandrubber crosscheck {case} --live --write-reference --out DIR` with {program} installed to create it", path.display(), code = code.name(), program = code.program())]
    MissingReference {
        case: String,
        code: Code,
        path: PathBuf,
    },
    #[error("cannot read '{}': {source}", path.display())]
    Read {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("cannot write '{}': {source}", path.display())]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("'{}', line {line}: {message}", path.display())]
    BadCsv {
        path: PathBuf,
        line: u64,
        message: String,
    },
    #[error("'{}': {message}", path.display())]
    BadJson { path: PathBuf, message: String },
    #[error("'{}': {message}", path.display())]
    BadFile { path: PathBuf, message: String },
    #[error("{program}: {message}{}", log.as_ref().map(|l| format!(" (log: {})", l.display())).unwrap_or_default())]
    External {
        program: String,
        message: String,
        log: Option<PathBuf>,
    },
    #[error("case '{case}' cannot be run by {code}: {message}", code = code.name())]
    Unmapped {
        case: String,
        code: Code,
        message: String,
    },
    #[error(transparent)]
    Output(#[from] OutputError),
    #[error(transparent)]
    Io(#[from] crate::io::atomic::IoError),
    #[error(transparent)]
    Vtk(#[from] crate::io::vtk::VtkError),
    #[error(transparent)]
    Plot(#[from] crate::io::plot::PlotError),
}

/// The committed references, `reference/` of this crate.
pub fn default_reference_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference")
}

/// Our run of a case for one seed.
#[derive(Debug, Clone)]
pub struct OurRun {
    pub history: History,
    /// `state.json` text and its world before the first step.
    pub state_json: String,
    pub initial: World,
    pub steps: u64,
    pub record_every: u64,
}

/// Builds the world of `case` for `seed` (its scenario through [`config::from_str`], then the
/// case's `setup`).
pub fn load_case(case: &Case, seed: u64) -> Result<config::Loaded, HarnessError> {
    let text = (case.scenario)(seed);
    let mut loaded = config::from_str(&text, &format!("<case {}>", case.id), Path::new("."))
        .map_err(|source| HarnessError::Scenario {
            case: case.id.to_string(),
            source,
        })?;
    (case.setup)(&mut loaded.world);
    Ok(loaded)
}

/// The world a run starts from, its length, and the top-plate servo of a shear case.
struct Start {
    world: World,
    steps: u64,
    every: u64,
    servo: Option<shear_case::ServoExport>,
}

fn start(case: &Case, seed: u64) -> Result<Start, HarnessError> {
    if let Some(prepare) = case.prepared {
        let p = prepare(seed).map_err(|message| HarnessError::Prepare {
            case: case.id.to_string(),
            message,
        })?;
        return Ok(Start {
            world: p.world,
            steps: p.steps,
            every: p.record_every,
            servo: Some(p.servo),
        });
    }
    let loaded = load_case(case, seed)?;
    Ok(Start {
        world: loaded.world,
        steps: loaded.steps,
        every: loaded.output.history_every,
        servo: None,
    })
}

/// The start of `case` for `seed` and its `state.json` text.
fn exported(case: &Case, seed: u64) -> Result<(Start, String), HarnessError> {
    let s = start(case, seed)?;
    let mut st = state::export(
        &s.world,
        case.id,
        case.title,
        seed,
        s.steps,
        s.every,
        case.vtk_every,
        &case.columns,
    );
    st.servo = s.servo.clone();
    let json = st.to_json();
    Ok((s, json))
}

/// The initial world of `case` for `seed`, its `state.json` text, the number of steps and the
/// recording interval, without running it (what another code is started from).
pub fn export_state(case: &Case, seed: u64) -> Result<(World, String, u64, u64), HarnessError> {
    let (s, json) = exported(case, seed)?;
    Ok((s.world, json, s.steps, s.every))
}

/// Runs `case` for `seed` in our engine, recording its probes at steps `0, k, 2k, …` and the
/// last (`k = output.history_every` of the scenario, or the prepared case's interval); writes a
/// VTK series (physical time) into `vtk_dir` when given. A servo-held plate (case 9) gets its
/// velocity after the forces of each step, before the probes are read.
/// The loop runs on a pool thread ([`crate::parallel::on_worker`]).
pub fn run_ours(case: &Case, seed: u64, vtk_dir: Option<&Path>) -> Result<OurRun, HarnessError> {
    crate::parallel::on_worker(|| run_ours_here(case, seed, vtk_dir))
}

/// [`run_ours`] on the calling thread.
fn run_ours_here(case: &Case, seed: u64, vtk_dir: Option<&Path>) -> Result<OurRun, HarnessError> {
    let (
        Start {
            mut world,
            steps,
            every,
            servo: servo_export,
        },
        state_json,
    ) = exported(case, seed)?;
    let initial = world.clone();
    let mut servo = servo_export.as_ref().map(|s| {
        (
            s.wall,
            crate::scenario::shear::servo::Servo::new(s.target, s.v_max),
        )
    });
    let rec = Recorder::new(&world, &case.columns);
    let mut h = History::new(case.columns.iter().map(|c| c.name.clone()).collect());
    let mut pvd = vtk_dir.map(|d| PvdSeries::new(&d.join("series.pvd")));
    if let Some(d) = vtk_dir {
        std::fs::create_dir_all(d.join("vtk")).map_err(|source| HarnessError::Write {
            path: d.join("vtk"),
            source,
        })?;
    }
    let mut frame = 0;
    for k in 0..steps {
        world.compute_forces();
        if let Some((wall, s)) = servo.as_mut() {
            s.apply(&mut world, *wall);
        }
        let last = k + 1 == steps;
        if k % every == 0 || last {
            h.push(k, world.time, rec.row(&world, &case.columns));
        }
        if let (Some(d), Some(p)) = (vtk_dir, pvd.as_mut()) {
            if k == 0 || last || (case.vtk_every > 0 && k % case.vtk_every == 0) {
                let files = output::write_frame(&world, &d.join("vtk"), frame)?;
                for (part, (name, file)) in files.iter().enumerate() {
                    p.add(world.time, part as u32, name, &format!("vtk/{file}"));
                }
                frame += 1;
            }
        }
        world.integrate();
    }
    if let Some(p) = pvd {
        p.write()?;
    }
    Ok(OurRun {
        history: h,
        state_json,
        initial,
        steps,
        record_every: every,
    })
}

/// Where a history of `code` for `seed` lives under a case folder.
pub fn history_path(case: &Case, root: &Path, code: Code, seed: u64) -> PathBuf {
    seed_dir(case, &root.join(case.id), seed).join(code.history_file())
}

fn seed_dir(case: &Case, case_dir: &Path, seed: u64) -> PathBuf {
    match case.kind {
        Kind::Deterministic => case_dir.to_path_buf(),
        Kind::Ensemble { .. } | Kind::Curves { .. } => case_dir.join(format!("seed_{seed}")),
    }
}

/// Loads the committed reference of `code` for every seed of `case`.
pub fn load_reference(case: &Case, dir: &Path, code: Code) -> Result<Vec<History>, HarnessError> {
    case.seeds()
        .into_iter()
        .map(|seed| {
            let p = history_path(case, dir, code, seed);
            History::read_csv(&p).map_err(|e| match e {
                HarnessError::MissingFile { path } => HarnessError::MissingReference {
                    case: case.id.to_string(),
                    code,
                    path,
                },
                e => e,
            })
        })
        .collect()
}

/// The `provenance.json` of a reference folder: one entry per (code, seed).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct ProvenanceFile {
    pub case: String,
    pub runs: Vec<ProvenanceEntry>,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize, PartialEq)]
pub struct ProvenanceEntry {
    /// `yade` or `liggghts`.
    pub code: String,
    #[serde(flatten)]
    pub run: Provenance,
}

/// Reads `reference/<case>/provenance.json` (empty when absent).
pub fn read_provenance(case: &Case, dir: &Path) -> Result<ProvenanceFile, HarnessError> {
    let p = dir.join(case.id).join("provenance.json");
    match std::fs::read_to_string(&p) {
        Ok(t) => serde_json::from_str(&t).map_err(|e| HarnessError::BadJson {
            path: p,
            message: e.to_string(),
        }),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(ProvenanceFile {
            case: case.id.to_string(),
            runs: Vec::new(),
        }),
        Err(source) => Err(HarnessError::Read { path: p, source }),
    }
}

/// A committed reference must hold every column its checks compare and cover our run
/// ([`compare::covers`]): otherwise it was made by another script version or run length, and
/// the error names its file instead of failing every row of the table.
fn check_reference(
    case: &Case,
    dir: &Path,
    code: Code,
    checks: &[Check],
    ours: &[History],
    reference: &[History],
) -> Result<(), HarnessError> {
    for ((o, h), seed) in ours.iter().zip(reference).zip(case.seeds()) {
        let path = history_path(case, dir, code, seed);
        let bad = |message: String| HarnessError::BadFile {
            path: path.clone(),
            message,
        };
        let missing: Vec<&str> = checks
            .iter()
            .map(|c| c.column)
            .filter(|c| h.index(c).is_none())
            .collect();
        if !missing.is_empty() {
            return Err(bad(format!(
                "no column {} (the case compares {}); regenerate it with `sandrubber crosscheck {} --live --write-reference`",
                missing.iter().map(|c| format!("'{c}'")).collect::<Vec<_>>().join(", "),
                checks.iter().map(|c| c.column).collect::<Vec<_>>().join(", "),
                case.id
            )));
        }
        compare::covers(o, h).map_err(|e| {
            bad(format!(
                "{e}; regenerate it with `sandrubber crosscheck {} --live --write-reference`",
                case.id
            ))
        })?;
    }
    Ok(())
}

/// Writes a live result as the committed reference of `code`, `seed`.
fn write_reference(
    case: &Case,
    dir: &Path,
    code: Code,
    seed: u64,
    h: &History,
    prov: &Provenance,
) -> Result<(), HarnessError> {
    let p = history_path(case, dir, code, seed);
    if let Some(parent) = p.parent() {
        std::fs::create_dir_all(parent).map_err(|source| HarnessError::Write {
            path: parent.to_path_buf(),
            source,
        })?;
    }
    h.write_csv(&p)?;
    let mut pf = read_provenance(case, dir)?;
    pf.case = case.id.to_string();
    pf.runs
        .retain(|r| !(r.code == code.key() && r.run.seed == seed));
    pf.runs.push(ProvenanceEntry {
        code: code.key().to_string(),
        run: prov.clone(),
    });
    pf.runs
        .sort_by(|a, b| (&a.code, a.run.seed).cmp(&(&b.code, b.run.seed)));
    let text = serde_json::to_string_pretty(&pf).expect("provenance serialises");
    crate::io::atomic::write_atomic(&dir.join(case.id).join("provenance.json"), text.as_bytes())?;
    Ok(())
}

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Case ids; empty = the quick cases, or every case with `all`.
    pub cases: Vec<String>,
    pub all: bool,
    /// Reference codes to rerun instead of reading their committed references (`--live`: all).
    pub live: Vec<Code>,
    /// Store the live results as the committed references.
    pub write_reference: bool,
    pub out: PathBuf,
    pub reference_dir: PathBuf,
    /// Write VTK series and plots (off in the test suite, for speed).
    pub artefacts: bool,
    /// Runs of one case's seeds at once, ours and the live references' (each single-threaded);
    /// `None`: [`crate::parallel::jobs_for`].
    pub jobs: Option<usize>,
}

/// Where a reference history came from in a report.
#[derive(Debug, Clone)]
pub struct Source {
    pub code: Code,
    /// `live` or `committed`.
    pub live: bool,
    pub program: String,
    pub date: String,
}

/// The outcome of one case.
#[derive(Debug, Clone)]
pub struct CaseReport {
    pub id: String,
    pub number: String,
    pub title: String,
    pub rows: Vec<Row>,
    /// Live result against the committed reference (only with `live`, when one is committed).
    pub drift: Vec<Row>,
    pub sources: Vec<Source>,
    /// Remarks (stale references, stiffness checks, errors of one code).
    pub notes: Vec<String>,
    /// A failure that prevented (part of) the comparison.
    pub errors: Vec<String>,
}

impl CaseReport {
    pub fn passed(&self) -> bool {
        self.errors.is_empty() && self.rows.iter().chain(&self.drift).all(|r| r.pass)
    }

    /// The report as text; numbers through `fmt` (`compare::sci` or `compare::rounded`).
    pub fn text(&self, fmt: fn(f64) -> String, with_notes: bool) -> String {
        let mut s = format!(
            "== case {} `{}`: {} — {}\n",
            self.number,
            self.id,
            self.title,
            if self.passed() { "pass" } else { "FAIL" }
        );
        for src in &self.sources {
            s += &format!(
                "   {}: {} ({}{})\n",
                src.code.name(),
                if src.live {
                    "live run"
                } else {
                    "committed reference"
                },
                src.program,
                if with_notes && !src.date.is_empty() {
                    format!(", {}", src.date)
                } else {
                    String::new()
                }
            );
        }
        if !self.rows.is_empty() {
            s += &compare::table(&self.rows, fmt, with_notes);
        }
        if !self.drift.is_empty() {
            s += "   live result against the committed reference:\n";
            s += &compare::table(&self.drift, fmt, false);
            for r in self.drift.iter().filter(|r| !r.pass) {
                s += &format!(
                    "   drift of {} ({}): {}\n",
                    r.quantity,
                    r.code.name(),
                    r.note
                );
            }
        }
        for n in &self.notes {
            if with_notes {
                s += &format!("   note: {n}\n");
            }
        }
        for e in &self.errors {
            s += &format!("   error: {e}\n");
        }
        s
    }
}

/// The definition printed above the tables.
pub const RELATIVE: &str = "relative difference = |ours − reference| / max|reference| over the \
compared history (max and RMS over the recorded steps); ensembles: difference of the seed-averaged \
window means over |mean reference|, tolerance max(stated, spread over seeds)";

/// The cases selected by `names`/`all`.
pub fn select(names: &[String], all: bool) -> Result<Vec<Case>, HarnessError> {
    let every = cases::all();
    if names.is_empty() {
        return Ok(every.into_iter().filter(|c| all || c.quick).collect());
    }
    names
        .iter()
        .map(|n| {
            cases::find(n).ok_or_else(|| HarnessError::UnknownCase {
                name: n.clone(),
                known: every.iter().map(|c| c.id).collect::<Vec<_>>().join(", "),
            })
        })
        .collect()
}

/// The `--list` text.
pub fn list() -> String {
    let mut s = String::new();
    for c in cases::all() {
        let refs: Vec<&str> = c.references.iter().map(|r| r.code.name()).collect();
        s += &format!(
            "{:<3} {:<15} {}  [vs {}{}]\n",
            c.number,
            c.id,
            c.title,
            refs.join(", "),
            if c.quick {
                ""
            } else {
                "; only with --all or by name"
            }
        );
    }
    s
}

fn mkdir(p: &Path) -> Result<(), HarnessError> {
    std::fs::create_dir_all(p).map_err(|source| HarnessError::Write {
        path: p.to_path_buf(),
        source,
    })
}

/// One live run's result and its wall time in seconds.
type Timed = (Result<external::LiveRun, HarnessError>, f64);

/// The live runs of `code` for every seed of `case`, up to `jobs` at once, each with its wall
/// time in seconds, in seed order.
///
/// YADE and LIGGGHTS run single-threaded here (`OMP_NUM_THREADS=1`, no `-j`), and the seeds are
/// independent processes in their own scratch folders, so running them side by side changes no
/// result, only the wall time ([`crate::parallel::jobs_for`]). The results are taken in seed
/// order, so the report does not depend on which run finished first.
fn live_runs(
    case: &Case,
    code: Code,
    ours: &[OurRun],
    seeds: &[u64],
    case_dir: &Path,
    jobs: Option<usize>,
    log: &mut dyn FnMut(&str),
) -> Vec<Timed> {
    let jobs = crate::parallel::jobs_for(seeds.len(), jobs);
    if seeds.len() > 1 {
        log(&format!(
            "{}: {} runs of {} seeds, {jobs} at a time",
            case.id,
            code.name(),
            seeds.len()
        ));
    }
    let one = |k: usize| {
        let (run, seed) = (&ours[k], seeds[k]);
        let keep = seed_dir(case, case_dir, seed).join(code.key());
        let t0 = std::time::Instant::now();
        let r = external::run(
            code,
            case,
            seed,
            &run.initial,
            &run.state_json,
            run.steps,
            run.record_every,
            &keep,
        );
        (r, t0.elapsed().as_secs_f64())
    };
    crate::parallel::side_by_side(seeds.len(), jobs, one)
}

/// Our runs of `case` for every seed, each with its wall time in seconds, in seed order.
///
/// The seeds of a statistical case run side by side (`jobs_for`), each on a
/// one-thread pool of its own: independent runs share no data, so this is the cheapest use of
/// the cores (the mini shear's steps are too short to gain much from a second thread). One
/// seed, or `jobs` = 1, runs each seed on all the threads of the current pool. Results do not
/// depend on the thread count, so neither choice changes a number.
fn our_runs(
    case: &Case,
    seeds: &[u64],
    case_dir: &Path,
    opts: &Options,
) -> Vec<Result<(OurRun, f64), HarnessError>> {
    let jobs = crate::parallel::jobs_for(seeds.len(), opts.jobs);
    let one = |k: usize| {
        let d = seed_dir(case, case_dir, seeds[k]);
        let vtk = opts.artefacts.then(|| d.join("ours"));
        let t0 = std::time::Instant::now();
        run_ours(case, seeds[k], vtk.as_deref()).map(|r| (r, t0.elapsed().as_secs_f64()))
    };
    crate::parallel::independent(seeds.len(), jobs, one)
}

/// Runs one case: our engine for every seed, then each reference code (live or committed),
/// comparisons, plots. Errors of one code are reported in the case, not returned.
pub fn run_case(
    case: &Case,
    opts: &Options,
    log: &mut dyn FnMut(&str),
) -> Result<CaseReport, HarnessError> {
    let case_dir = opts.out.join(case.id);
    mkdir(&case_dir)?;
    let mut rep = CaseReport {
        id: case.id.to_string(),
        number: case.number.to_string(),
        title: case.title.to_string(),
        rows: Vec::new(),
        drift: Vec::new(),
        sources: Vec::new(),
        notes: Vec::new(),
        errors: Vec::new(),
    };
    let seeds = case.seeds();
    for &seed in &seeds {
        mkdir(&seed_dir(case, &case_dir, seed))?;
    }
    let mut ours = Vec::new();
    for (result, &seed) in our_runs(case, &seeds, &case_dir, opts)
        .into_iter()
        .zip(&seeds)
    {
        let (run, secs) = result?;
        let d = seed_dir(case, &case_dir, seed);
        log(&format!(
            "{}: our run{} done in {:.1} s ({} steps, {} rows)",
            case.id,
            if seeds.len() > 1 {
                format!(" (seed {seed})")
            } else {
                String::new()
            },
            secs,
            run.steps,
            run.history.len()
        ));
        crate::io::atomic::write_atomic(&d.join("state.json"), run.state_json.as_bytes())?;
        run.history.write_csv(&d.join("ours_history.csv"))?;
        ours.push(run);
    }
    let our_h: Vec<History> = ours.iter().map(|r| r.history.clone()).collect();
    // References whose provenance cannot be read are of unknown origin (and cannot be checked
    // for staleness): the case is not compared with them.
    let (prov, references) = match read_provenance(case, &opts.reference_dir) {
        Ok(p) => (p, &case.references[..]),
        Err(e) => {
            rep.errors.push(e.to_string());
            (ProvenanceFile::default(), &[][..])
        }
    };
    let mut refs: Vec<(Code, Vec<History>)> = Vec::new();
    for r in references {
        let code = r.code;
        let committed = load_reference(case, &opts.reference_dir, code);
        let entry = |seed: u64| {
            prov.runs
                .iter()
                .find(|e| e.code == code.key() && e.run.seed == seed)
        };
        let is_live = opts.live.contains(&code);
        let used: Vec<History> = if is_live {
            let mut live = Vec::new();
            let mut failed = false;
            let done = live_runs(case, code, &ours, &seeds, &case_dir, opts.jobs, log);
            for ((result, secs), &seed) in done.into_iter().zip(&seeds) {
                match result {
                    Ok(lr) => {
                        log(&format!(
                            "{}: {} run{} done in {secs:.1} s",
                            case.id,
                            code.name(),
                            if seeds.len() > 1 {
                                format!(" (seed {seed})")
                            } else {
                                String::new()
                            },
                        ));
                        for l in &lr.summary {
                            if l.contains("stiffness check")
                                || l.contains(": clump ")
                                || l.contains("facet contacts")
                            {
                                rep.notes.push(format!(
                                    "{}: {}",
                                    code.name(),
                                    l.trim_start_matches("sandrubber_yade: ")
                                ));
                            }
                        }
                        if seed == seeds[0] {
                            rep.sources.push(Source {
                                code,
                                live: true,
                                program: lr.provenance.program.clone(),
                                date: lr.provenance.date.clone(),
                            });
                        }
                        if opts.write_reference {
                            write_reference(
                                case,
                                &opts.reference_dir,
                                code,
                                seed,
                                &lr.history,
                                &lr.provenance,
                            )?;
                            log(&format!(
                                "{}: wrote {}",
                                case.id,
                                history_path(case, &opts.reference_dir, code, seed).display()
                            ));
                        }
                        live.push(lr.history);
                    }
                    Err(e) => {
                        rep.errors.push(format!("{}: {e}", code.name()));
                        failed = true;
                        break;
                    }
                }
            }
            if failed {
                continue;
            }
            // Drift of the live result from the committed one (not when just rewritten).
            if !opts.write_reference {
                if let Ok(c) = &committed {
                    for (k, (l, cm)) in live.iter().zip(c).enumerate() {
                        for chk in &r.checks {
                            let mut row = compare::deterministic_row(l, cm, code, chk);
                            if seeds.len() > 1 {
                                row.quantity = format!("{} (seed {})", row.quantity, seeds[k]);
                            }
                            row.note = if row.compared == 0 {
                                format!("live against committed: {}", row.note)
                            } else {
                                "live against committed".into()
                            };
                            rep.drift.push(row);
                        }
                    }
                }
            }
            live
        } else {
            match committed.and_then(|c| {
                check_reference(case, &opts.reference_dir, code, &r.checks, &our_h, &c)?;
                Ok(c)
            }) {
                Ok(c) => {
                    let e = entry(seeds[0]);
                    rep.sources.push(Source {
                        code,
                        live: false,
                        program: e
                            .map(|e| e.run.program.clone())
                            .unwrap_or_else(|| "no provenance".into()),
                        date: e.map(|e| e.run.date.clone()).unwrap_or_default(),
                    });
                    c
                }
                Err(e) => {
                    rep.errors.push(e.to_string());
                    continue;
                }
            }
        };
        // A reference made from another state is stale.
        for (run, &seed) in ours.iter().zip(&seeds) {
            if let Some(e) = entry(seed) {
                let sha = sha256::hex_digest(run.state_json.as_bytes());
                if e.run.state_sha256 != sha && !(is_live && opts.write_reference) {
                    rep.notes.push(format!(
                        "{} reference{} was made from a different state.json (sha256 {}…, ours {}…): regenerate it with --live --write-reference",
                        code.name(),
                        if seeds.len() > 1 { format!(" seed {seed}") } else { String::new() },
                        &e.run.state_sha256[..12.min(e.run.state_sha256.len())],
                        &sha[..12]
                    ));
                }
            }
        }
        rep.rows
            .extend(compare::case_rows(case, code, &our_h, &used));
        refs.push((code, used));
    }
    if opts.artefacts {
        let n = report::plots(case, &case_dir.join("plots"), &our_h, &refs)?;
        log(&format!(
            "{}: {n} plots in {}",
            case.id,
            case_dir.join("plots").display()
        ));
    }
    crate::io::atomic::write_atomic(
        &case_dir.join("summary.txt"),
        format!("{RELATIVE}\n\n{}", rep.text(compare::sci, true)).as_bytes(),
    )?;
    Ok(rep)
}

/// Runs the selected cases; writes `out/summary.txt`. Returns one report per case.
pub fn crosscheck(
    opts: &Options,
    log: &mut dyn FnMut(&str),
) -> Result<Vec<CaseReport>, HarnessError> {
    let selected = select(&opts.cases, opts.all)?;
    mkdir(&opts.out)?;
    let mut reports = Vec::new();
    for case in &selected {
        reports.push(run_case(case, opts, log)?);
    }
    let mut s = format!("{RELATIVE}\n\n");
    for r in &reports {
        s += &r.text(compare::sci, true);
        s.push('\n');
    }
    crate::io::atomic::write_atomic(&opts.out.join("summary.txt"), s.as_bytes())?;
    Ok(reports)
}
