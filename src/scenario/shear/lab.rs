//! The direct shear as a measured test: a run set up from a measurement's manifest, the model run
//! over several packings (its noise band) with a cache, synthetic measurements with a hidden
//! effect, and the comparison of a measurement with the model.
//!
//! [`run_model`] is the building block for diagnosis and calibration: the model with a set of
//! effect values on one packing seed, returning the curve and its lab features.

use super::config::ShearConfig;
use crate::analysis::lab::{self, Curve};
use crate::io::measurement::{Data, Measurement, Noise, ShearConditions, ShearCurve};
use crate::physics::effects::Effect;
use std::path::{Path, PathBuf};

/// Version of the cached simulation results; bump when the stored curve changes meaning.
const CACHE_VERSION: u32 = 1;

/// The run for a measured test: geometry and material from the manifest (box diameter and
/// height, grain sizes, rubber fraction, porosity, normal stress), everything else (laws,
/// effects, grain shapes and representation, fibres, time step, the quasi-static shear speed)
/// from the model. The lab's shear rate is not used: a DEM run at 0.8 mm/min would take years;
/// the model's speed keeps the inertial number quasi-static (reported by every run).
pub fn config_for(c: &ShearConditions, model: &ShearConfig) -> ShearConfig {
    let mut m = model.clone();
    m.box_.diameter = crate::units::Length(c.box_diameter);
    m.box_.height = crate::units::Length(c.box_height);
    m.specimen.grain_size_min = crate::units::Length(c.grain_size_min);
    m.specimen.grain_size_max = crate::units::Length(c.grain_size_max);
    m.specimen.rubber_fraction = c.rubber_fraction;
    m.specimen.porosity = c.porosity;
    m.loading.normal_stress = crate::units::Pressure(c.normal_stress);
    m
}

/// The conditions a run stands for (what `synth` writes into a manifest).
pub fn conditions_of(cfg: &ShearConfig) -> ShearConditions {
    ShearConditions {
        normal_stress: cfg.loading.normal_stress.0,
        rubber_fraction: cfg.specimen.rubber_fraction,
        porosity: cfg.specimen.porosity,
        box_diameter: cfg.box_.diameter.0,
        box_height: cfg.box_.height.0,
        grain_size_min: cfg.specimen.grain_size_min.0,
        grain_size_max: cfg.specimen.grain_size_max.0,
        shear_rate: cfg.loading.shear_velocity.0,
    }
}

/// One simulated test as a lab would record it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SimCurve {
    /// Nominal-area shear stress.
    pub nominal: Curve,
    /// The same with the stress on the overlap area.
    pub area_corrected_tau: Vec<f64>,
    pub sigma_n: Vec<f64>,
    pub seed: u64,
}

impl SimCurve {
    /// The curve with the stress convention of a measurement.
    pub fn curve(&self, area_corrected: bool) -> Curve {
        let mut c = self.nominal.clone();
        if area_corrected {
            c.tau = self.area_corrected_tau.clone();
        }
        c
    }
}

/// The cache key of a run: SHA-256 of the run's description (with the effect values), the seed,
/// the material laws it resolves to (a material file named by path may change) and the program
/// version.
pub fn cache_key(cfg: &ShearConfig, materials: &crate::engine::world::MaterialTable) -> String {
    let mut c = cfg.clone();
    // The resolved effects hold function pointers (addresses differ between processes); the
    // `effects` table has the same content as names and values.
    c.active.clear();
    let text = format!(
        "{c:?}\n{materials:?}\nversion {} cache {CACHE_VERSION}",
        env!("CARGO_PKG_VERSION")
    );
    crate::harness::sha256::hex_digest(text.as_bytes())
}

/// Runs one direct shear (no VTK, no files) or reads it from `cache` (a folder; `None`: no
/// cache). `progress` gets the stages.
pub fn simulate(
    cfg: &ShearConfig,
    base: &Path,
    cache: Option<&Path>,
    progress: super::Progress,
) -> Result<SimCurve, String> {
    let materials =
        crate::io::config::materials(&cfg.materials, base).map_err(|e| e.to_string())?;
    let key = cache_key(cfg, &materials);
    let file = cache.map(|d| d.join(format!("shear-{key}.json")));
    if let Some(f) = &file {
        if let Ok(text) = std::fs::read_to_string(f) {
            if let Ok(s) = serde_json::from_str::<SimCurve>(&text) {
                progress(&format!("reused cached run {}", f.display()), 1.0);
                return Ok(s);
            }
        }
    }
    let cfg = &cfg.with_grain_effects();
    let shapes = super::grain_shapes(cfg, base)?;
    let out = super::run(cfg, &shapes, &materials, progress, &mut |_, _| Ok(()))?;
    // A specimen that did not carry its normal stress is no result of the model: refused here,
    // so that no comparison, diagnosis or calibration silently uses it (nor caches it).
    let dev = out.servo.max_window_deviation;
    if !out.servo.usable() {
        return Err(format!(
            "run '{}' (seed {}{}): the servo did not hold σn = {:.4e} Pa (off by {:.0} % over a row interval; usable runs stay within {:.0} %): the specimen did not carry its normal stress, so its τ is not a result; change the model (e.g. a smaller effect value) or its preparation",
            cfg.name,
            cfg.run.seed,
            cfg.active
                .iter()
                .map(|a| format!(", {} = {:.4e}", a.effect.name, a.value))
                .collect::<String>(),
            cfg.loading.normal_stress.0,
            100.0 * dev,
            100.0 * super::measure::SERVO_USABLE
        ));
    }
    let s = SimCurve {
        nominal: Curve {
            dh: out.rows.iter().map(|r| r.shear_displacement).collect(),
            tau: out.rows.iter().map(|r| r.tau).collect(),
            dv: out.rows.iter().map(|r| r.plate_rise).collect(),
        },
        area_corrected_tau: out.rows.iter().map(|r| r.tau_area_corrected).collect(),
        sigma_n: out.rows.iter().map(|r| r.sigma_n).collect(),
        seed: cfg.run.seed,
    };
    if let (Some(f), Some(dir)) = (&file, cache) {
        // A cache that cannot be written is not an error: the run is simply not reused.
        if std::fs::create_dir_all(dir).is_ok() {
            let json = serde_json::to_string(&s).map_err(|e| e.to_string())?;
            let _ = crate::io::atomic::write_atomic(f, json.as_bytes());
        }
    }
    Ok(s)
}

/// The model with the effects `effects` (name, SI value; added to those of `model`) on packing
/// `seed`: its curve and lab features. The building block of diagnosis and calibration.
pub fn run_model(
    model: &ShearConfig,
    registry: &[&'static Effect],
    effects: &[(&str, f64)],
    seed: u64,
    base: &Path,
    cache: Option<&Path>,
    progress: super::Progress,
) -> Result<(SimCurve, lab::Features), String> {
    let mut cfg = model.clone();
    for &(name, v) in effects {
        cfg.set_effect(registry, name, v)?;
    }
    cfg.run.seed = seed;
    let s = simulate(&cfg, base, cache, progress)?;
    let f = lab::features(&s.nominal);
    Ok((s, f))
}

/// Gaussian samples from a seeded generator (Box–Muller).
fn gaussians(seed: u64, n: usize) -> Vec<f64> {
    use rand::{Rng, SeedableRng};
    // A stream distinct from the packing's: the noise seed is the run seed plus a constant.
    let mut rng = rand_pcg::Pcg64::seed_from_u64(seed ^ 0x6e6f_6973_6500_0000);
    (0..n)
        .map(|_| {
            let (u1, u2): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
            (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
        })
        .collect()
}

/// A synthetic measurement: the model (with `hidden` switched on, if given) on each packing of
/// `seeds` (one specimen each: the first is the test, the others its replicates), τ and the
/// vertical displacement perturbed by Gaussian noise of standard deviations `noise` (seeded by
/// the specimen's seed), written to `out` as `test.csv` (+ `rep2.csv`, …) + `measurement.toml`.
/// The first row (before shearing) is dropped, as a lab's record starts at the first reading.
#[allow(clippy::too_many_arguments)]
pub fn synth(
    model: &ShearConfig,
    registry: &[&'static Effect],
    hidden: Option<(&str, f64)>,
    noise: Noise,
    seeds: &[u64],
    base: &Path,
    cache: Option<&Path>,
    out: &Path,
    progress: super::Progress,
) -> Result<PathBuf, String> {
    if seeds.is_empty() {
        return Err("synth: no packing seed given".into());
    }
    let effects: Vec<(&str, f64)> = hidden.into_iter().collect();
    let mut curves = Vec::with_capacity(seeds.len());
    for &seed in seeds {
        let (s, _) = run_model(model, registry, &effects, seed, base, cache, &mut *progress)?;
        let n = s.nominal.dh.len();
        let g = gaussians(seed, 2 * n);
        curves.push(ShearCurve {
            dh: s.nominal.dh[1..].to_vec(),
            tau: (1..n)
                .map(|k| s.nominal.tau[k] + noise.shear_stress * g[k])
                .collect(),
            dv: (1..n)
                .map(|k| s.nominal.dv[k] + noise.vertical_displacement * g[n + k])
                .collect(),
            sigma_n: Some(s.sigma_n[1..].to_vec()),
        });
    }
    let what = match hidden {
        Some((e, v)) => format!("hidden effect {e} = {v}"),
        None => "no hidden effect".into(),
    };
    let specimens = match seeds {
        [one] => format!("packing seed {one}"),
        _ => format!(
            "{} specimens on packing seeds {}",
            seeds.len(),
            seeds
                .iter()
                .map(|s| s.to_string())
                .collect::<Vec<_>>()
                .join(", ")
        ),
    };
    let comment = format!(
        "synthetic measurement by sandrubber synth from '{}', {what}, {specimens}, noise σ_τ = {} Pa, σ_v = {} m",
        model.name, noise.shear_stress, noise.vertical_displacement
    );
    crate::io::measurement::write_shear(out, &conditions_of(model), &curves, noise, &comment)
}

/// A measurement compared with the model over several packing seeds.
pub struct Report {
    pub comparison: lab::Comparison,
    pub config: ShearConfig,
    pub seeds: Vec<u64>,
    pub simulated: Vec<SimCurve>,
}

/// The measured replicates of a direct-shear measurement, as curves.
pub fn measured_curves(m: &Measurement) -> Result<(Vec<Curve>, &ShearConditions), String> {
    match &m.data {
        Data::DirectShear { conditions, curves } => Ok((
            curves
                .iter()
                .map(|c| Curve {
                    dh: c.dh.clone(),
                    tau: c.tau.clone(),
                    dv: c.dv.clone(),
                })
                .collect(),
            conditions,
        )),
        Data::FibreTension { .. } => Err(format!(
            "{}: test: a fibre tension measurement cannot be compared with a direct-shear model; expected test = \"direct_shear\"",
            m.manifest.display()
        )),
    }
}

/// Runs (or reuses) the model set up from the measurement's manifest on `seeds` and compares.
pub fn compare(
    m: &Measurement,
    model: &ShearConfig,
    seeds: &[u64],
    base: &Path,
    cache: Option<&Path>,
    progress: super::Progress,
) -> Result<Report, String> {
    let (measured, cond) = measured_curves(m)?;
    let cfg = config_for(cond, model);
    // The seeds are independent runs: with more than one thread in the pool they run side by
    // side, each on one thread of its own (cheaper than one run at a time on all threads: a
    // run's steps are short, see `parallel`). The results do not depend on it.
    let jobs = rayon::current_num_threads();
    let progress = std::sync::Mutex::new(progress);
    let one = |k: usize| {
        let mut c = cfg.clone();
        c.run.seed = seeds[k];
        let mut say = |what: &str, f: f64| {
            if let Ok(mut p) = progress.lock() {
                p(&format!("seed {}: {what}", seeds[k]), f);
            }
        };
        say("model run", 0.0);
        simulate(&c, base, cache, &mut say)
    };
    let sims = crate::parallel::independent(seeds.len(), jobs, one)
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    let curves: Vec<Curve> = sims.iter().map(|s| s.curve(m.area_corrected)).collect();
    let comparison = lab::compare(
        &measured,
        (m.noise.shear_stress, m.noise.vertical_displacement),
        &curves,
    );
    Ok(Report {
        comparison,
        config: cfg,
        seeds: seeds.to_vec(),
        simulated: sims,
    })
}

/// Writes `compare_features.csv`, `compare_phases.csv` and the overlay `compare.png` into `dir`
/// (atomically) and returns the table as text (the features and phases outside the combined
/// noise marked `OUTSIDE`, and a last line saying where the model fails).
pub fn write_report(dir: &Path, m: &Measurement, r: &Report) -> Result<String, String> {
    use std::fmt::Write;
    let c = &r.comparison;
    let scale = |unit: &'static str| -> (f64, &'static str) {
        match unit {
            "Pa" => (1e-3, "kPa"),
            "m" => (1e3, "mm"),
            "Pa/m" => (1e-6, "kPa/mm"),
            u => (1.0, if u == "1" { "" } else { u }),
        }
    };
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{} against model '{}' over seeds {:?} ({}; z = (model − measured)/√(σ² + σ²); outside the noise: |z| > {:.2}, Student's t 95 % for {} degrees of freedom)",
        m.manifest.display(),
        r.config.name,
        r.seeds,
        if c.replicates >= 2 {
            format!("{} replicates: ±σ of each mean", c.replicates)
        } else {
            "one specimen: ±σ its stated noise and the model's spread of one more run".to_string()
        },
        c.threshold,
        c.dof
    );
    let _ = writeln!(
        t,
        "{:<20} {:>12} {:>10} {:>12} {:>10} {:>7}  unit",
        "feature", "measured", "±σ", "model", "±σ", "z"
    );
    let mut fcsv =
        String::from("feature,unit,measured,measured_sd,model,model_sd,z,outside_noise\n");
    for f in &c.features {
        let (k, u) = scale(f.unit);
        let _ = writeln!(
            t,
            "{:<20} {:>12.4} {:>10.4} {:>12.4} {:>10.4} {:>7.2}  {}{}",
            f.name,
            f.measured * k,
            f.measured_sd * k,
            f.simulated * k,
            f.simulated_sd * k,
            f.z,
            u,
            if f.fails { "  OUTSIDE" } else { "" }
        );
        let _ = writeln!(
            fcsv,
            "{},{},{:e},{:e},{:e},{:e},{:e},{}",
            f.name, f.unit, f.measured, f.measured_sd, f.simulated, f.simulated_sd, f.z, f.fails
        );
    }
    let _ = writeln!(
        t,
        "{:<20} {:>17} {:>11} {:>7} {:>11} {:>7}",
        "curve error", "dh range (mm)", "rms τ kPa", "z τ", "rms dv mm", "z dv"
    );
    let mut pcsv =
        String::from("phase,dh_from_m,dh_to_m,rms_tau_Pa,z_tau,rms_dv_m,z_dv,outside_noise\n");
    let overall =
        std::iter::once(("overall", &c.overall)).chain(c.phases.iter().map(|p| (p.phase.key(), p)));
    for (name, p) in overall {
        let range = if p.from.is_nan() {
            "(empty)".to_string()
        } else {
            format!("{:>8.3}–{:<8.3}", p.from * 1e3, p.to * 1e3)
        };
        let _ = writeln!(
            t,
            "{:<20} {:>17} {:>11.3} {:>7.2} {:>11.4} {:>7.2}{}",
            name,
            range,
            p.rms_tau * 1e-3,
            p.z_tau,
            p.rms_dv * 1e3,
            p.z_dv,
            if p.fails { "  OUTSIDE" } else { "" }
        );
        let _ = writeln!(
            pcsv,
            "{name},{:e},{:e},{:e},{:e},{:e},{:e},{}",
            p.from, p.to, p.rms_tau, p.z_tau, p.rms_dv, p.z_dv, p.fails
        );
    }
    let bad_f: Vec<&str> = c
        .features
        .iter()
        .filter(|f| f.fails)
        .map(|f| f.name)
        .collect();
    let bad_p: Vec<&str> = c
        .phases
        .iter()
        .filter(|p| p.fails)
        .map(|p| p.phase.key())
        .collect();
    if bad_f.is_empty() && bad_p.is_empty() && !c.overall.fails {
        let _ = writeln!(
            t,
            "verdict: the model is within the combined noise everywhere"
        );
    } else {
        let _ = writeln!(
            t,
            "verdict: the model fails in features [{}] and phases [{}]{}",
            bad_f.join(", "),
            bad_p.join(", "),
            if c.overall.fails {
                " (overall curve error outside the noise)"
            } else {
                ""
            }
        );
    }
    let io = |e: crate::io::atomic::IoError| e.to_string();
    crate::io::atomic::write_atomic(&dir.join("compare_features.csv"), fcsv.as_bytes())
        .map_err(io)?;
    crate::io::atomic::write_atomic(&dir.join("compare_phases.csv"), pcsv.as_bytes())
        .map_err(io)?;
    crate::io::atomic::write_atomic(&dir.join("compare.txt"), t.as_bytes()).map_err(io)?;
    crate::io::plot_compare::write_overlay(
        &dir.join("compare.png"),
        &format!(
            "{} vs model '{}' (shaded: phases outside the noise)",
            m.manifest.display(),
            r.config.name
        ),
        c,
    )
    .map_err(|e| e.to_string())?;
    Ok(t)
}

/// The peak and residual Mohr–Coulomb envelopes (c, φ) of several measurements at different
/// normal stresses, measured against the model: the measured uncertainty by 256 draws of the
/// measured features within their σ (seeded), the model's as the spread of the envelopes fitted
/// seed by seed, weighted by the replicate count as the features are (`analysis::lab::weights`).
/// Writes `envelopes.csv` into `dir`; returns the table.
pub fn write_envelopes(dir: &Path, runs: &[(f64, Report)]) -> Result<String, String> {
    use rand::{Rng, SeedableRng};
    use std::fmt::Write;
    let sigma: Vec<f64> = runs.iter().map(|r| r.0).collect();
    let mut t =
        String::from("envelope            measured ±σ              model ±σ                 z\n");
    let mut csv = String::from(
        "envelope,parameter,unit,measured,measured_sd,model,model_sd,z,outside_noise\n",
    );
    for (which, name) in [(0usize, "peak_tau"), (2, "residual_tau")] {
        let meas: Vec<(f64, f64)> = runs
            .iter()
            .map(|(_, r)| {
                let f = &r.comparison.features[which];
                debug_assert_eq!(f.name, name);
                (f.measured, f.measured_sd)
            })
            .collect();
        let Some((c0, p0)) = lab::envelope(&sigma, &meas.iter().map(|m| m.0).collect::<Vec<_>>())
        else {
            return Err("envelopes need at least two distinct normal stresses".into());
        };
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let (mut cs, mut ps) = (Vec::new(), Vec::new());
        for _ in 0..256 {
            let tau: Vec<f64> = meas
                .iter()
                .map(|&(m, s)| {
                    let (u1, u2): (f64, f64) = (rng.gen::<f64>().max(1e-300), rng.gen());
                    m + s * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
                })
                .collect();
            if let Some((c, p)) = lab::envelope(&sigma, &tau) {
                cs.push(c);
                ps.push(p);
            }
        }
        let nseeds = runs.iter().map(|r| r.1.simulated.len()).min().unwrap_or(0);
        let (mut sc, mut sp) = (Vec::new(), Vec::new());
        for k in 0..nseeds {
            let tau: Vec<f64> = runs
                .iter()
                .map(|(_, r)| {
                    let c = r.simulated[k].curve(false);
                    let f = lab::features(&lab::resample(&c, &r.comparison.grid)).values();
                    f[which]
                })
                .collect();
            if let Some((c, p)) = lab::envelope(&sigma, &tau) {
                sc.push(c);
                sp.push(p);
            }
        }
        // The model's envelope spread weighted as the features' (the measured draws already are).
        let reps = runs
            .iter()
            .map(|r| r.1.comparison.replicates)
            .min()
            .unwrap_or(1);
        let w = lab::weights(reps, nseeds);
        for (par, unit, m0, ms, ss) in [("c", "Pa", c0, &cs, &sc), ("phi", "deg", p0, &ps, &sp)] {
            let (_, msd) = lab::mean_std(ms);
            let (sm, ssd) = lab::mean_std(ss);
            let ssd = ssd * w.model;
            let comb = (msd * msd + ssd * ssd).sqrt();
            let z = if comb > 0.0 { (sm - m0) / comb } else { 0.0 };
            let fails = z.abs() > w.threshold;
            let k = if unit == "Pa" { 1e-3 } else { 1.0 };
            let u = if unit == "Pa" { "kPa" } else { "°" };
            let _ = writeln!(
                t,
                "{name:<12} {par:<4} {:>10.3} ±{:<8.3} {:>10.3} ±{:<8.3} {z:>6.2} {u}{}",
                m0 * k,
                msd * k,
                sm * k,
                ssd * k,
                if fails { "  OUTSIDE" } else { "" }
            );
            let _ = writeln!(
                csv,
                "{name},{par},{unit},{m0:e},{msd:e},{sm:e},{ssd:e},{z:e},{fails}"
            );
        }
    }
    crate::io::atomic::write_atomic(&dir.join("envelopes.csv"), csv.as_bytes())
        .map_err(|e| e.to_string())?;
    Ok(t)
}
