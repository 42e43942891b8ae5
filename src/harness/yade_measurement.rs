//! A lab measurement made by YADE rather than by us (`sandrubber yade-measurement`,
//! `reference/mini_shear_rolling/`): the shear stage of cross-check case 9 run by YADE from our
//! exported states with rolling resistance on every sand contact (PFC rrlinear, `kr = ks·R̄²`,
//! `|M| ≤ μr·R̄·Fn`; `yade_scripts/mini_shear_rolling.py`), and once more with μr = 0 (the same
//! script and laws with a zero moment: the effect's size in YADE, and a null case). Each YADE
//! history becomes a lab record as our direct shear writes one (`io::measurement::shear_csv`):
//! rows every `run.record_every_strain` of the case's run file, rounded to whole recorded rows,
//! τ and σn the means of the recorded instants of the row's interval (a load cell's average),
//! the displacements the row's instant, the row before shearing dropped. The seeds are
//! replicates of one manifest whose conditions are the case's recipe, so that `sandrubber
//! compare --config scenarios/shear_case9.toml` builds the same specimens.

use super::cases::{self, Code};
use super::external;
use super::history::History;
use super::HarnessError;
use crate::io::measurement::ShearCurve;
use serde::Serialize;
use std::path::{Path, PathBuf};

/// The YADE script (compiled in, `yade_scripts/`).
pub const SCRIPT: &str = "mini_shear_rolling.py";

/// What to make.
#[derive(Debug, Clone)]
pub struct Options {
    /// Output folder (`reference/mini_shear_rolling` to regenerate the committed one).
    pub out: PathBuf,
    /// Rolling friction μr of the measurement.
    pub mu_r: f64,
    /// Packing seeds of case 9 (replicates).
    pub seeds: Vec<u64>,
}

/// Peak τ and final plate rise of one lab record.
#[derive(Debug, Clone, Serialize)]
pub struct Figures {
    pub seed: u64,
    pub mu_r: f64,
    pub peak_tau_pa: f64,
    pub final_dv_m: f64,
    pub yade_seconds: f64,
}

#[derive(Serialize)]
struct Run {
    mu_r: f64,
    #[serde(flatten)]
    provenance: external::Provenance,
    /// `yade_checks.json` `rolling` of the run: the constants set and the material-level mapping.
    rolling: serde_json::Value,
}

#[derive(Serialize)]
struct ProvenanceFile {
    about: String,
    regenerate: String,
    mapping: String,
    conversion: String,
    runs: Vec<Run>,
    figures: Vec<Figures>,
}

fn err(message: String) -> HarnessError {
    HarnessError::External {
        program: "yade".into(),
        message,
        log: None,
    }
}

fn write(path: &Path, text: &str) -> Result<(), HarnessError> {
    crate::io::atomic::write_atomic(path, text.as_bytes()).map_err(HarnessError::from)
}

/// A YADE history of case 9 as a lab record: a row every `m` recorded rows (`m` the lab interval
/// in steps over the recording interval, rounded), τ and σn averaged over the row's interval.
pub fn lab_record(
    h: &History,
    lab_every_steps: u64,
    record_every: u64,
) -> Result<ShearCurve, String> {
    let col = |name: &str| {
        h.column(name)
            .ok_or_else(|| format!("the history has no column '{name}'"))
    };
    let (dh, tau, sn, dv) = (
        col("shear_disp_m")?,
        col("tau_Pa")?,
        col("sigma_n_Pa")?,
        col("plate_rise_m")?,
    );
    let m = ((lab_every_steps as f64 / record_every.max(1) as f64).round() as usize).max(1);
    let mut c = ShearCurve {
        dh: Vec::new(),
        tau: Vec::new(),
        dv: Vec::new(),
        sigma_n: Some(Vec::new()),
    };
    let mut end = m;
    while end < h.len() {
        let mean = |v: &[f64]| v[end + 1 - m..=end].iter().sum::<f64>() / m as f64;
        c.dh.push(dh[end]);
        c.tau.push(mean(&tau));
        c.dv.push(dv[end]);
        if let Some(s) = c.sigma_n.as_mut() {
            s.push(mean(&sn));
        }
        end += m;
    }
    if c.dh.len() < 3 || c.dh.windows(2).any(|w| w[1] <= w[0]) {
        return Err(format!(
            "{} lab rows from {} recorded rows: expected at least 3 with increasing displacement",
            c.dh.len(),
            h.len()
        ));
    }
    Ok(c)
}

fn manifest(
    comment: &str,
    c: &crate::io::measurement::ShearConditions,
    files: &[String],
) -> String {
    crate::io::measurement::manifest_text(comment, c, files, None)
}

/// Porosity of the consolidated specimen (spheres between the bottom and top plates of the box).
fn porosity(w: &crate::engine::world::World, diameter: f64) -> Option<f64> {
    use crate::engine::wall::WallShape;
    let z = |name: &str| {
        w.walls
            .iter()
            .find(|x| x.name == name)
            .and_then(|x| match &x.shape {
                WallShape::Plane { point, .. } => Some(point.z + x.displacement.z),
                _ => None,
            })
    };
    let h = z("top")? - z("bottom")?;
    let vs: f64 = w
        .state
        .spheres
        .radius
        .iter()
        .map(|r| 4.0 / 3.0 * std::f64::consts::PI * r * r * r)
        .sum();
    Some(1.0 - vs / (std::f64::consts::PI * 0.25 * diameter * diameter * h))
}

/// Runs YADE on case 9's states for every seed with `opts.mu_r` and with μr = 0 and writes the
/// two measurements, the raw histories and `provenance.json` into `opts.out`. Returns a summary.
pub fn make(opts: &Options, log: &mut dyn FnMut(&str)) -> Result<String, HarnessError> {
    if !(opts.mu_r > 0.0 && opts.mu_r < 10.0) {
        return Err(err(format!(
            "--mu-r: expected a rolling friction in (0, 10), got {}",
            opts.mu_r
        )));
    }
    if opts.seeds.len() < 2 {
        return Err(err(
            "--seeds: expected at least two seeds (the replicates give the measurement's scatter)"
                .into(),
        ));
    }
    let case =
        cases::find("mini_shear").ok_or_else(|| err("case 'mini_shear' is missing".into()))?;
    let out = &opts.out;
    let mkdir = |p: &Path| {
        std::fs::create_dir_all(p).map_err(|source| HarnessError::Write {
            path: p.to_path_buf(),
            source,
        })
    };
    let cfg = super::shear_case::config(opts.seeds[0]);
    let conditions = crate::scenario::shear::lab::conditions_of(&cfg);
    let mut runs = Vec::new();
    let mut figures = Vec::new();
    let mut porosities = Vec::new();
    let variants = [
        (opts.mu_r, PathBuf::new()),
        (0.0, PathBuf::from("without_rolling")),
    ];
    let mut files: Vec<Vec<String>> = vec![Vec::new(), Vec::new()];
    let mut curves: Vec<Vec<(u64, ShearCurve)>> = vec![Vec::new(), Vec::new()];
    for &seed in &opts.seeds {
        let (world, state_json, steps, every) = super::export_state(&case, seed)?;
        let lab_every = {
            let c = super::shear_case::config(seed);
            (c.run.record_every_strain * c.box_.diameter.0
                / c.loading.shear_velocity.0
                / world.params.dt)
                .round() as u64
        };
        if let Some(p) = porosity(&world, cfg.box_.diameter.0) {
            porosities.push(p);
        }
        for (k, (mu, sub)) in variants.iter().enumerate() {
            let tag = if *mu > 0.0 { "rolling" } else { "without" };
            let keep = out.join("histories").join(format!("{tag}_seed_{seed}"));
            let t0 = std::time::Instant::now();
            let lr = external::run_script(
                Code::Yade,
                &case,
                SCRIPT,
                &[format!("{mu}")],
                seed,
                &world,
                &state_json,
                steps,
                every,
                &keep,
            )?;
            let secs = t0.elapsed().as_secs_f64();
            log(&format!(
                "seed {seed}, μr = {mu}: YADE done in {secs:.0} s ({} rows)",
                lr.history.len()
            ));
            // Keep only the history and the checks of the raw run (no VTK, no state copy:
            // `sandrubber crosscheck mini_shear --out DIR` writes the state again).
            let checks: serde_json::Value = std::fs::read_to_string(keep.join("yade_checks.json"))
                .ok()
                .and_then(|t| serde_json::from_str(&t).ok())
                .unwrap_or(serde_json::Value::Null);
            for extra in ["vtk", "series.pvd", "state.json"] {
                let p = keep.join(extra);
                let _ = std::fs::remove_dir_all(&p);
                let _ = std::fs::remove_file(&p);
            }
            let curve = lab_record(&lr.history, lab_every, every)
                .map_err(|m| err(format!("seed {seed}, μr = {mu}: {m}")))?;
            let peak = curve.tau.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
            figures.push(Figures {
                seed,
                mu_r: *mu,
                peak_tau_pa: peak,
                final_dv_m: *curve.dv.last().unwrap_or(&f64::NAN),
                yade_seconds: secs,
            });
            let dir = out.join(sub);
            mkdir(&dir)?;
            let name = format!("seed_{seed}.csv");
            write(
                &dir.join(&name),
                &crate::io::measurement::shear_csv(&curve, conditions.normal_stress),
            )?;
            files[k].push(name);
            curves[k].push((seed, curve));
            runs.push(Run {
                mu_r: *mu,
                provenance: lr.provenance,
                rolling: checks.get("rolling").cloned().unwrap_or_default(),
            });
        }
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len().max(1) as f64;
    let seeds: Vec<String> = opts.seeds.iter().map(|s| s.to_string()).collect();
    let phi = if porosities.is_empty() {
        String::from("not computed")
    } else {
        format!(
            "{:.4}–{:.4}",
            porosities.iter().cloned().fold(f64::INFINITY, f64::min),
            porosities.iter().cloned().fold(f64::NEG_INFINITY, f64::max)
        )
    };
    let mut summary = String::new();
    for (k, (mu, sub)) in variants.iter().enumerate() {
        let comment = format!(
            "# A measurement made by YADE 2023.02a (not by sandrubber): the shear stage of cross-check case 9\n\
             # (src/harness/shear_case.rs, scenarios/shear_case9.toml) run by yade_scripts/{SCRIPT} from our\n\
             # exported consolidated specimens, seeds {} (data = first seed, replicates = the others),\n\
             # {}. Porosity: the recipe's target (what\n\
             # `compare` prepares from); after consolidation {phi}. τ on the nominal area, mean over each row's\n\
             # interval; provenance in {}provenance.json; regenerate: sandrubber yade-measurement --mu-r {} --out DIR.\n",
            seeds.join(", "),
            if *mu > 0.0 {
                format!("rolling resistance μr = {mu} on every sand contact (PFC rrlinear)")
            } else {
                "μr = 0 (the same script and laws, zero rolling moment)".into()
            },
            if *mu > 0.0 { "" } else { "../" },
            opts.mu_r
        );
        write(
            &out.join(sub).join("measurement.toml"),
            &manifest(&comment, &conditions, &files[k]),
        )?;
        let f: Vec<&Figures> = figures.iter().filter(|f| f.mu_r == *mu).collect();
        let peaks: Vec<f64> = f.iter().map(|f| f.peak_tau_pa).collect();
        let dvs: Vec<f64> = f.iter().map(|f| f.final_dv_m).collect();
        summary.push_str(&format!(
            "μr = {mu}: peak τ {} kPa (mean {:.1}), final dv {} µm (mean {:.1})\n",
            peaks
                .iter()
                .map(|p| format!("{:.1}", p * 1e-3))
                .collect::<Vec<_>>()
                .join(" / "),
            mean(&peaks) * 1e-3,
            dvs.iter()
                .map(|d| format!("{:.1}", d * 1e6))
                .collect::<Vec<_>>()
                .join(" / "),
            mean(&dvs) * 1e6
        ));
    }
    let prov = ProvenanceFile {
        about: format!(
            "YADE-made measurements of the case-9 direct shear: measurement.toml with rolling resistance μr = {}, without_rolling/measurement.toml with μr = 0; seeds {}; raw YADE histories and checks in histories/",
            opts.mu_r,
            seeds.join(", ")
        ),
        regenerate: format!(
            "sandrubber yade-measurement --mu-r {} --seeds {} --out reference/mini_shear_rolling (YADE on the PATH; each seed's state is prepared by our engine as in `sandrubber crosscheck mini_shear`)",
            opts.mu_r,
            seeds.join(",")
        ),
        mapping: "YADE Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm, always_use_moment_law) on CohFrictMat(isCohesive=False, momentRotationLaw=True, alphaKtw=0); normal and shear law as FrictPhys (kn, ks from the same moduli, checked in yade_checks.json), friction angle the smaller of the two materials'. Material-level rolling constants: the equal-radius mapping alphaKr = 1/4 (kr = R1·R2·ks/4) and etaRoll = μr/2 (limit min(etaRoll·R)·|Fn|), which give PFC rrlinear kr = ks·R̄², μr·R̄·|Fn| (R̄ = R1R2/(R1+R2)) only for equal radii: over the contacts of these specimens (r = 0.32–0.51 mm) kr would be up to +4.9 % too stiff and the limit up to −17.8 % too low (the `rolling` ratios per run). So every 20 steps the script sets each new contact's exact kr = ks·R̄² and maxRollPl = μr·R̄ (sphere–facet contacts: R̄ = r, as our rrlinear against a wall); a contact runs at most 20 steps with the material-level values".into(),
        conversion: "lab rows every run.record_every_strain (0.25 % strain) rounded to whole recorded rows (32 × 39 steps): τ (x force on the upper ring and rim / πD²/4) and σn the means of the recorded instants of the interval, dh and the plate rise (dilation > 0) at the row's instant; the row before shearing dropped".into(),
        runs,
        figures,
    };
    let json = serde_json::to_string_pretty(&prov).map_err(|e| err(e.to_string()))?;
    write(&out.join("provenance.json"), &(json + "\n"))?;
    Ok(summary)
}
