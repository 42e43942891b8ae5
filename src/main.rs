//! The `sandrubber` binary: a thin layer over the library (errors printed once, exit code 2).

mod cli;

use anyhow::{Context, Result};
use clap::Parser;
use cli::{Cli, Command};
use indicatif::{ProgressBar, ProgressStyle};
use sandrubber::{bench, driver, io::config};
use std::path::{Path, PathBuf};

/// Counts allocations for `sandrubber bench` (off, one relaxed load per allocation, otherwise).
#[global_allocator]
static ALLOC: bench::alloc::Counting = bench::alloc::Counting;

fn main() {
    let cli = Cli::parse();
    if let Err(e) = try_main(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

/// What `diagnose` and `calibrate` need before their model runs: at least two packing seeds (a
/// noise band), a fresh output folder (without the run folder's `vtk/`, which they do not use
/// at the top) and the worker pool.
fn model_runs_setup(
    seeds: &[u64],
    out: &Path,
    force: bool,
    threads: Option<u16>,
) -> Result<rayon::ThreadPool> {
    if seeds.len() < 2 {
        anyhow::bail!("--seeds: expected at least two packing seeds, got {seeds:?}");
    }
    driver::prepare_dir(out, force)?;
    let _ = std::fs::remove_dir(out.join("vtk"));
    Ok(pool(threads)?.0)
}

fn pool(threads: Option<u16>) -> Result<(rayon::ThreadPool, usize)> {
    let n = threads
        .map(usize::from)
        .unwrap_or_else(sandrubber::parallel::cores);
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .context("cannot start the worker threads")?;
    Ok((p, n))
}

fn parse_variant(v: &str) -> Result<sandrubber::scenario::shear::config::Variant> {
    use sandrubber::scenario::shear::config::Variant;
    Ok(match v {
        "clumps" => Variant::Clumps,
        "spheres" => Variant::Spheres,
        "spheres_rolling" => Variant::SpheresRolling,
        _ => anyhow::bail!("--variant: expected clumps, spheres or spheres_rolling, got '{v}'"),
    })
}

fn parse_stress(s: &str) -> Result<f64> {
    let v = sandrubber::units::parse(s.trim(), sandrubber::units::Dim::Pressure)
        .map_err(|e| anyhow::anyhow!("--stress: {e}"))?;
    if !(v > 0.0 && v.is_finite()) {
        anyhow::bail!("--stress: expected a stress > 0, got '{s}'");
    }
    Ok(v)
}

/// The shear run description from a file or a preset, with command-line overrides.
fn shear_config(
    config: &Option<PathBuf>,
    preset: &str,
    rubber: Option<f64>,
    stress: Option<&str>,
    variant: Option<&str>,
    seed: Option<u64>,
) -> Result<(sandrubber::scenario::shear::config::ShearConfig, PathBuf)> {
    use sandrubber::scenario::shear::config as sc;
    let (text, file, base) = match config {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("{}: cannot read", p.display()))?,
            p.display().to_string(),
            p.parent().map(PathBuf::from).unwrap_or_default(),
        ),
        None => (
            format!("preset = \"{preset}\"\n"),
            format!("(preset {preset})"),
            PathBuf::from("."),
        ),
    };
    if text.trim().is_empty() {
        anyhow::bail!("{file}: is empty; expected at least `preset = \"mini\"`");
    }
    let mut cfg = sc::from_str(&text, &file)?;
    if let Some(w) = rubber {
        cfg.specimen.rubber_fraction = w;
    }
    if let Some(s) = stress {
        cfg.loading.normal_stress = sandrubber::units::Pressure(parse_stress(s)?);
    }
    if let Some(v) = variant {
        cfg.specimen.variant = parse_variant(v)?;
    }
    if let Some(s) = seed {
        cfg.run.seed = s;
    }
    sc::validate(&cfg, &format!("{file} with the command-line values"))?;
    Ok((cfg, base))
}

/// An effect of `reg` by name, or an error listing the known ones.
fn find_effect(
    reg: &[&'static sandrubber::physics::effects::Effect],
    name: &str,
    flag: &str,
) -> Result<&'static sandrubber::physics::effects::Effect> {
    let name = name.trim();
    reg.iter().copied().find(|e| e.name == name).ok_or_else(|| {
        let names: Vec<&str> = reg.iter().map(|e| e.name).collect();
        anyhow::anyhow!(
            "{flag}: unknown name '{name}'; expected one of: {}",
            names.join(", ")
        )
    })
}

/// `EFFECT=VALUE` with the value checked against the effect's range.
fn effect_value(
    reg: &[&'static sandrubber::physics::effects::Effect],
    text: &str,
    flag: &str,
) -> Result<(&'static sandrubber::physics::effects::Effect, f64)> {
    let (name, value) = text
        .split_once('=')
        .ok_or_else(|| anyhow::anyhow!("{flag}: expected EFFECT=VALUE, got '{text}'"))?;
    let e = find_effect(reg, name, flag)?;
    let v = e
        .parse(value.trim().trim_matches('"'))
        .map_err(|m| anyhow::anyhow!("{flag} {}: {m}", e.name))?;
    Ok((e, v))
}

/// Reads direct-shear measurements (all before any output is made).
fn read_measurements(paths: &[PathBuf]) -> Result<Vec<sandrubber::io::measurement::Measurement>> {
    let ms: Vec<_> = paths
        .iter()
        .map(|p| sandrubber::io::measurement::load(p))
        .collect::<Result<_, _>>()?;
    for m in &ms {
        sandrubber::scenario::shear::lab::measured_curves(m).map_err(|e| anyhow::anyhow!(e))?;
    }
    Ok(ms)
}

/// Progress of a shear run: a bar on a terminal, and one line per stage (also in logs of
/// non-interactive runs, where the bar is hidden).
fn stage_printer() -> (ProgressBar, impl FnMut(&str, f64)) {
    let bar = ProgressBar::new(1000);
    bar.set_style(
        ProgressStyle::with_template("{msg:24} {bar:40} {percent:>3}%  elapsed {elapsed}")
            .expect("valid template"),
    );
    let mut last_stage = String::new();
    let t0 = std::time::Instant::now();
    let handle = bar.clone();
    let cb = move |stage: &str, f: f64| {
        if stage != last_stage {
            let line = format!("[{:7.1} s] {stage}", t0.elapsed().as_secs_f64());
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
            last_stage = stage.to_string();
        }
        bar.set_message(stage.to_string());
        bar.set_position((f.clamp(0.0, 1.0) * 1000.0) as u64);
    };
    (handle, cb)
}

/// Reads a model run file for `synth`/`compare` (with the built-in effect registry).
fn model_config(
    path: &std::path::Path,
) -> Result<(sandrubber::scenario::shear::config::ShearConfig, PathBuf)> {
    use sandrubber::scenario::shear::config as sc;
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{}: cannot read", path.display()))?;
    if text.trim().is_empty() {
        anyhow::bail!(
            "{}: is empty; expected at least `preset = \"mini\"`",
            path.display()
        );
    }
    let cfg = sc::from_str(&text, &path.display().to_string())?;
    Ok((cfg, path.parent().map(PathBuf::from).unwrap_or_default()))
}

fn try_main(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Check { scenario } => {
            let loaded = config::load(&scenario)?;
            for l in &loaded.info {
                println!("{l}");
            }
            println!("{}: ok", scenario.display());
            Ok(())
        }
        Command::Run {
            scenario,
            checkpoint_every,
            resume,
            out,
            threads,
            force,
        } => {
            if let Some(dir) = resume {
                let (pool, n) = pool(threads)?;
                let mut cb = |_: u64, _: u64, _: f64| {};
                let summary = pool.install(|| driver::resume(&dir, checkpoint_every, &mut cb))?;
                println!(
                    "resumed and finished {}: {} steps, {:.4e} s simulated, {:.3e} sphere-steps/s on {n} thread(s)",
                    dir.display(),
                    summary.steps,
                    summary.time,
                    summary.sphere_steps_per_second
                );
                return Ok(());
            }
            let scenario = scenario.context("a scenario file is required")?;
            let loaded = config::load(&scenario)?;
            let name = scenario
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "run".into());
            let dir = out.unwrap_or_else(|| PathBuf::from("runs").join(&name));
            if !force && dir.join(driver::CHECKPOINT).exists() {
                anyhow::bail!(
                    "{}: holds an unfinished run with a checkpoint; continue it with `sandrubber run --resume {}`, or replace it with --force",
                    dir.display(),
                    dir.display()
                );
            }
            driver::prepare_dir(&dir, force)?;
            let (pool, n) = pool(threads)?;
            eprintln!("{}: {}", scenario.display(), loaded.info.join("; "));
            let steps = loaded.steps;
            let bar = ProgressBar::new(steps);
            bar.set_style(
                ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} steps  {per_sec}  t = {msg}  ETA {eta}",
                )
                .expect("valid template"),
            );
            let mut cb = |k: u64, _n: u64, t: f64| {
                bar.set_position(k);
                bar.set_message(format!("{t:.4e} s"));
            };
            let summary =
                pool.install(|| driver::run(loaded, &dir, &name, n, checkpoint_every, &mut cb))?;
            bar.finish_and_clear();
            println!(
                "{} steps, {:.4e} s simulated, {:.1} s wall, {:.3e} sphere-steps/s on {n} thread(s), {} list rebuilds",
                summary.steps, summary.time, summary.wall_seconds, summary.sphere_steps_per_second, summary.rebuilds
            );
            println!(
                "wrote {} (history.csv, series.pvd with {} frames, manifest.json)",
                dir.display(),
                summary.frames
            );
            Ok(())
        }
        Command::Effects => {
            print!(
                "{}",
                sandrubber::physics::effects::table(sandrubber::physics::effects::builtin())
            );
            Ok(())
        }
        Command::Measurement { manifest } => {
            use sandrubber::io::measurement::{self, Data};
            let m = measurement::load(&manifest)?;
            match &m.data {
                Data::DirectShear { conditions, curves } => {
                    println!("{}: direct shear, {} curve(s) of {} rows; {:?}; area-corrected τ: {}; noise σ_τ = {} Pa, σ_v = {} m",
                        manifest.display(), curves.len(), curves[0].dh.len(), conditions, m.area_corrected,
                        m.noise.shear_stress, m.noise.vertical_displacement);
                }
                Data::FibreTension {
                    fibre_length,
                    fibre_width,
                    curves,
                } => {
                    println!("{}: fibre tension of a {fibre_length} × {fibre_width} m fibre, {} curve(s) of {} rows; noise σ_F = {} N",
                        manifest.display(), curves.len(), curves[0].elongation.len(), m.noise.force);
                }
            }
            Ok(())
        }
        Command::Synth {
            config: cfg_path,
            hidden,
            noise,
            noise_vertical,
            seed,
            replicates,
            out,
            force,
            threads,
        } => {
            use sandrubber::units::{parse, Dim};
            let (cfg, base) = model_config(&cfg_path)?;
            let reg = sandrubber::physics::effects::builtin();
            let hidden = match &hidden {
                None => None,
                Some(h) => {
                    let (name, value) = h.split_once('=').ok_or_else(|| {
                        anyhow::anyhow!("--hidden: expected EFFECT=VALUE, got '{h}'")
                    })?;
                    let name = name.trim();
                    let e = reg.iter().find(|e| e.name == name).ok_or_else(|| {
                        let names: Vec<&str> = reg.iter().map(|e| e.name).collect();
                        anyhow::anyhow!(
                            "--hidden: unknown effect '{name}'; expected one of: {}",
                            names.join(", ")
                        )
                    })?;
                    let v = e
                        .parse(value.trim().trim_matches('"'))
                        .map_err(|m| anyhow::anyhow!("--hidden {name}: {m}"))?;
                    Some((e.name, v))
                }
            };
            let noise = sandrubber::io::measurement::Noise {
                shear_stress: parse(&noise, Dim::Pressure)
                    .map_err(|e| anyhow::anyhow!("--noise: {e}"))?,
                vertical_displacement: parse(&noise_vertical, Dim::Length)
                    .map_err(|e| anyhow::anyhow!("--noise-vertical: {e}"))?,
                force: 0.0,
            };
            if noise.shear_stress < 0.0 || noise.vertical_displacement < 0.0 {
                anyhow::bail!("--noise, --noise-vertical: expected standard deviations ≥ 0");
            }
            driver::prepare_dir(&out, force)?;
            let _ = std::fs::remove_dir(out.join("vtk"));
            let (pool, _) = pool(threads)?;
            let (bar, mut cb) = stage_printer();
            let res = pool.install(|| {
                let seeds: Vec<u64> = (0..replicates).map(|k| seed.wrapping_add(k)).collect();
                sandrubber::scenario::shear::lab::synth(
                    &cfg, reg, hidden, noise, &seeds, &base, None, &out, &mut cb,
                )
            });
            bar.finish_and_clear();
            match res {
                Ok(p) => {
                    let reps = if replicates > 1 {
                        format!(" (+ replicates rep2.csv … rep{replicates}.csv)")
                    } else {
                        String::new()
                    };
                    println!(
                        "wrote {} and {}{reps}",
                        p.display(),
                        out.join("test.csv").display()
                    );
                    Ok(())
                }
                Err(e) => {
                    let _ = std::fs::remove_dir_all(&out);
                    Err(anyhow::anyhow!(e))
                }
            }
        }
        Command::Compare {
            measurement,
            config: cfg_path,
            seeds,
            out,
            force,
            cache,
            no_cache,
            threads,
        } => {
            use sandrubber::scenario::shear::lab;
            // Read everything first: a bad input leaves no output folder behind.
            let ms: Vec<_> = measurement
                .iter()
                .map(|p| sandrubber::io::measurement::load(p))
                .collect::<Result<_, _>>()?;
            for m in &ms {
                lab::measured_curves(m).map_err(|e| anyhow::anyhow!(e))?;
            }
            let (cfg, base) = model_config(&cfg_path)?;
            if seeds.is_empty() {
                anyhow::bail!("--seeds: expected at least one seed");
            }
            driver::prepare_dir(&out, force)?;
            let _ = std::fs::remove_dir(out.join("vtk"));
            let (pool, _) = pool(threads)?;
            let cache = (!no_cache).then_some(cache.as_path());
            let (bar, mut cb) = stage_printer();
            let mut peaks = Vec::new();
            for (k, m) in ms.iter().enumerate() {
                let dir = if ms.len() == 1 {
                    out.clone()
                } else {
                    out.join(format!("m{}", k + 1))
                };
                std::fs::create_dir_all(&dir)
                    .with_context(|| format!("{}: cannot create", dir.display()))?;
                let r = pool
                    .install(|| lab::compare(m, &cfg, &seeds, &base, cache, &mut cb))
                    .map_err(|e| anyhow::anyhow!(e))?;
                let text = lab::write_report(&dir, m, &r).map_err(|e| anyhow::anyhow!(e))?;
                // The table is printed with the bar out of the way.
                bar.suspend(|| print!("{text}"));
                peaks.push((r.config.loading.normal_stress.0, r));
            }
            bar.finish_and_clear();
            if peaks.len() >= 3 {
                let text = lab::write_envelopes(&out, &peaks).map_err(|e| anyhow::anyhow!(e))?;
                print!("{text}");
            }
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Diagnose {
            measurement,
            config: cfg_path,
            candidates,
            probe,
            tune,
            seeds,
            no_vtk,
            out,
            force,
            cache,
            no_cache,
            threads,
        } => {
            use sandrubber::scenario::shear::diagnose as dgn;
            let reg = sandrubber::physics::effects::builtin();
            let ms = read_measurements(&measurement)?;
            let (cfg, base) = model_config(&cfg_path)?;
            let cands: Vec<&'static sandrubber::physics::effects::Effect> = if candidates.is_empty()
            {
                reg.iter()
                    .copied()
                    .filter(|e| !cfg.active.iter().any(|a| a.effect.name == e.name))
                    .filter(|e| e.off != sandrubber::physics::effects::Off::Replaces)
                    .collect()
            } else {
                candidates
                    .iter()
                    .map(|n| find_effect(reg, n, "--candidates"))
                    .collect::<Result<_>>()?
            };
            let mut probes: Vec<(&'static sandrubber::physics::effects::Effect, f64)> =
                cands.iter().map(|e| (*e, dgn::default_probe(e))).collect();
            for p in &probe {
                let (e, v) = effect_value(reg, p, "--probe")?;
                match probes.iter_mut().find(|(c, _)| c.name == e.name) {
                    Some(slot) => slot.1 = v,
                    None => anyhow::bail!("--probe {}: not among the candidates", e.name),
                }
            }
            let tune = tune
                .iter()
                .filter(|t| !t.trim().is_empty())
                .map(|n| {
                    find_effect(
                        sandrubber::physics::effects::parameters::PARAMETERS,
                        n,
                        "--tune",
                    )
                })
                .collect::<Result<Vec<_>>>()?;
            let pool = model_runs_setup(&seeds, &out, force, threads)?;
            let cache = (!no_cache).then_some(cache.as_path());
            let log = |s: &str| eprintln!("{s}");
            let plan = dgn::Plan {
                model: &cfg,
                registry: reg,
                candidates: probes,
                tune,
                seeds: seeds.clone(),
                base: &base,
                cache,
                log: &log,
            };
            let res = pool
                .install(|| dgn::diagnose(&ms, &plan))
                .map_err(|e| anyhow::anyhow!(e))?;
            let mut evidence = Vec::new();
            if !no_vtk {
                let top = res
                    .diagnosis
                    .candidates
                    .first()
                    .map(|c| (c.name.clone(), c.value));
                let first = &res.configs[0];
                eprintln!(
                    "VTK evidence runs (seed {}) into {}",
                    seeds[0],
                    out.display()
                );
                let mut c0 = first.clone();
                c0.run.seed = seeds[0];
                evidence.push(
                    pool.install(|| {
                        dgn::evidence_run(
                            &c0,
                            &[],
                            reg,
                            &base,
                            &out.join("vtk_baseline"),
                            "baseline",
                        )
                    })
                    .map_err(|e| anyhow::anyhow!(e))?,
                );
                if let Some((t, fitted)) = top {
                    // At the diagnosis' fitted value; at the upper probe when the fit is 0.
                    let v = if fitted > 0.0 {
                        fitted
                    } else {
                        plan.candidates
                            .iter()
                            .find(|(e, _)| e.name == t)
                            .map(|p| p.1)
                            .unwrap_or(0.0)
                    };
                    evidence.push(
                        pool.install(|| {
                            dgn::evidence_run(
                                &c0,
                                &[(t.as_str(), v)],
                                reg,
                                &base,
                                &out.join(format!("vtk_{t}")),
                                &format!("+{t} = {v:.3e}"),
                            )
                        })
                        .map_err(|e| anyhow::anyhow!(e))?,
                    );
                }
            }
            let text = dgn::write_report(&out, &ms, &plan, &res, &evidence)
                .map_err(|e| anyhow::anyhow!(e))?;
            print!("{text}");
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Calibrate {
            measurement,
            config: cfg_path,
            add,
            tune,
            bracket,
            seeds,
            max_iters,
            out,
            force,
            cache,
            no_cache,
            threads,
        } => {
            use sandrubber::physics::effects::parameters::PARAMETERS;
            use sandrubber::scenario::shear::calibrate as cal;
            let reg = sandrubber::physics::effects::builtin();
            let ms = read_measurements(&measurement)?;
            let (cfg, base) = model_config(&cfg_path)?;
            let model_text = std::fs::read_to_string(&cfg_path)
                .with_context(|| format!("{}: cannot read", cfg_path.display()))?;
            let e = find_effect(reg, &add, "--add")?;
            let mut params = vec![(e, e.range)];
            for t in tune.iter().filter(|t| !t.trim().is_empty()) {
                let p = find_effect(PARAMETERS, t, "--tune")?;
                params.push((p, p.range));
            }
            for b in &bracket {
                let (name, r) = b
                    .split_once('=')
                    .ok_or_else(|| anyhow::anyhow!("--bracket: expected NAME=LO:HI, got '{b}'"))?;
                let (lo, hi) = r.split_once(':').ok_or_else(|| {
                    anyhow::anyhow!("--bracket {name}: expected LO:HI, got '{r}'")
                })?;
                let slot = params
                    .iter_mut()
                    .find(|(p, _)| p.name == name.trim())
                    .ok_or_else(|| {
                        anyhow::anyhow!("--bracket {name}: not among the fitted parameters")
                    })?;
                let lo = slot
                    .0
                    .parse(lo.trim())
                    .map_err(|m| anyhow::anyhow!("--bracket {name}: {m}"))?;
                let hi = slot
                    .0
                    .parse(hi.trim())
                    .map_err(|m| anyhow::anyhow!("--bracket {name}: {m}"))?;
                if lo >= hi {
                    anyhow::bail!("--bracket {name}: expected LO < HI, got {lo} and {hi}");
                }
                slot.1 = (lo, hi);
            }
            let pool = model_runs_setup(&seeds, &out, force, threads)?;
            let cache = (!no_cache).then_some(cache.as_path());
            let log = |s: &str| eprintln!("{s}");
            let plan = cal::CalPlan {
                model: &cfg,
                registry: reg,
                params,
                seeds,
                base: &base,
                cache,
                max_iters,
                log: &log,
            };
            let res = pool
                .install(|| cal::calibrate(&ms, &plan))
                .map_err(|e| anyhow::anyhow!(e))?;
            let text = cal::write_outputs(&out, &model_text, &cfg.name, &res)
                .map_err(|e| anyhow::anyhow!(e))?;
            print!("{text}");
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Shear {
            config,
            preset,
            rubber,
            stress,
            variant,
            seed,
            out,
            threads,
            force,
            estimate,
            checkpoint_every,
            resume,
        } => {
            use sandrubber::scenario::shear;
            if let Some(dir) = resume {
                let (pool, n) = pool(threads)?;
                let (bar, mut cb) = stage_printer();
                let (summary, _, _) = pool
                    .install(|| shear::resume(&dir, checkpoint_every, &mut cb))
                    .map_err(|e| anyhow::anyhow!(e))?;
                bar.finish_and_clear();
                println!("{summary}");
                println!("resumed and finished {} on {n} thread(s)", dir.display());
                return Ok(());
            }
            let (mut cfg, base) = shear_config(
                &config,
                &preset,
                rubber,
                stress.as_deref(),
                variant.as_deref(),
                seed,
            )?;
            let (pool, n) = pool(threads)?;
            if estimate || cfg.preset.as_deref() == Some("paper") {
                let materials = config::materials(&cfg.materials, &base)?;
                let shapes = shear::grain_shapes(&cfg, &base).map_err(|e| anyhow::anyhow!(e))?;
                let e = pool
                    .install(|| shear::estimate(&cfg, &shapes, &materials))
                    .map_err(|e| anyhow::anyhow!(e))?;
                println!(
                    "estimate for {}: {} grains, {} fibres, {} spheres; dt {:.3e} s (set by {}); steps: preparation ≤ {}, consolidation ≤ {}, shear {}; {:.3e} sphere-steps/s on {n} thread(s) (measured over {} steps of the loose first layer, {} list rebuilds among them); wall time ≥ {:.1} h at that speed (a dense specimen is 1.5–2× slower: `sandrubber bench --scenario P` times the paper grains consolidated); ~{:.0} bytes per sphere in the world's arrays",
                    cfg.name, e.grains, e.fibres, e.spheres, e.dt, e.dt_set_by, e.preparation_steps,
                    e.consolidation_steps, e.shear_steps, e.sphere_steps_per_second,
                    shear::ESTIMATE_STEPS, e.timed_rebuilds, e.hours, e.bytes_per_sphere
                );
                if cfg.run.dt_rule.from_contacts() {
                    println!(
                        "  run.dt_rule = \"{}\": consolidation and shear will run at the step of the prepared specimen's contacts, known once it is prepared, and counted here at the bound's (on the paper grains at a tenth of the paper volume it was 2.57 × the bound's: `sandrubber bench --scenario P` measures it)",
                        cfg.run.dt_rule.key()
                    );
                }
                if cfg.run.dt_rule == shear::config::DtRule::Adaptive {
                    println!(
                        "  run.dt_rule = \"adaptive\": the compaction's step is set at every build of the near lists from their pairs, never below the bound's; its steps are counted here at the bound's (the summary reports the steps each layer took)"
                    );
                }
                if estimate {
                    return Ok(());
                }
            }
            if let Some(n) = checkpoint_every {
                cfg.run.checkpoint_every = n;
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("runs").join(&cfg.name));
            if !force && dir.join(shear::CHECKPOINT).exists() {
                anyhow::bail!(
                    "{}: holds an unfinished run with a checkpoint; continue it with `sandrubber shear --resume {}`, or replace it with --force",
                    dir.display(),
                    dir.display()
                );
            }
            driver::prepare_dir(&dir, force)?;
            let (bar, mut cb) = stage_printer();
            let (summary, _) = pool
                .install(|| shear::execute(&cfg, &base, &dir, &mut cb))
                .map_err(|e| anyhow::anyhow!(e))?;
            bar.finish_and_clear();
            println!("{summary}");
            println!(
                "wrote {} on {n} thread(s): shear.csv, summary.txt/json, tau.png, volumetric.png, coordination.png, strong_contacts.png, anisotropy.png, rose.png, vertical_section.png, fibre_*.png, series.pvd",
                dir.display()
            );
            Ok(())
        }
        Command::Sweep {
            config,
            preset,
            rubber,
            stress,
            variant,
            seeds,
            out,
            jobs_file,
            collect,
            threads,
        } => {
            use sandrubber::scenario::{shear, sweep};
            if collect {
                println!("{}", sweep::collect(&out).map_err(|e| anyhow::anyhow!(e))?);
                println!(
                    "wrote {}/summary.csv and the comparison plots",
                    out.display()
                );
                return Ok(());
            }
            let (base_cfg, base) = shear_config(&config, &preset, None, None, None, None)?;
            let stresses: Vec<f64> = stress
                .iter()
                .map(|s| parse_stress(s))
                .collect::<Result<_>>()?;
            let variants: Vec<_> = variant
                .iter()
                .map(|v| parse_variant(v))
                .collect::<Result<_>>()?;
            for &w in &rubber {
                if !(0.0..1.0).contains(&w) {
                    anyhow::bail!("--rubber: expected mass fractions in [0, 1), got {w}");
                }
            }
            let pts = sweep::points(&rubber, &stresses, &variants, &seeds);
            if let Some(jf) = jobs_file {
                let source = match &config {
                    Some(p) => p.display().to_string(),
                    None => format!("--preset {preset}"),
                };
                let exe = std::env::current_exe()
                    .map(|p| p.display().to_string())
                    .unwrap_or_else(|_| "sandrubber".into());
                let text = sweep::job_file(&exe, &source, &out, &pts);
                sandrubber::io::atomic::write_atomic(&jf, text.as_bytes())?;
                println!(
                    "wrote {} ({} runs); run them (e.g. `parallel < {}`), then `sandrubber sweep --collect --out {}`",
                    jf.display(),
                    pts.len(),
                    jf.display(),
                    out.display()
                );
                return Ok(());
            }
            std::fs::create_dir_all(&out)
                .with_context(|| format!("{}: cannot create", out.display()))?;
            let (pool, n) = pool(threads)?;
            for (k, p) in pts.iter().enumerate() {
                let cfg = p.config(&base_cfg);
                let dir = out.join(p.name());
                if dir.join("summary.json").is_file() {
                    println!("[{}/{}] {}: already done, kept", k + 1, pts.len(), p.name());
                    continue;
                }
                driver::prepare_dir(&dir, true)?;
                let mut cb = |_: &str, _: f64| {};
                let (text, _) = pool
                    .install(|| shear::execute(&cfg, &base, &dir, &mut cb))
                    .map_err(|e| anyhow::anyhow!("{}: {e}", p.name()))?;
                println!(
                    "[{}/{}] {} on {n} thread(s)\n{text}",
                    k + 1,
                    pts.len(),
                    p.name()
                );
            }
            println!("{}", sweep::collect(&out).map_err(|e| anyhow::anyhow!(e))?);
            Ok(())
        }
        Command::FibreTension {
            strain,
            velocity,
            out,
            force,
        } => {
            use sandrubber::physics::bond::parallel_bond::LinearPart;
            if strain.is_nan() || strain <= 0.0 || strain > 1.0 {
                anyhow::bail!("--strain must be in (0, 1], got {strain}");
            }
            if !velocity.is_finite() || velocity <= 0.0 {
                anyhow::bail!("--velocity must be > 0 m/s, got {velocity}");
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("runs/fibre-tension"));
            driver::prepare_dir(&dir, force)?;
            let opts = sandrubber::scenario::fibre_tension::Options {
                strain,
                velocity,
                parts: vec![
                    LinearPart::Compression,
                    LinearPart::Bilateral,
                    LinearPart::None,
                ],
            };
            let table = sandrubber::scenario::fibre_tension::run(&opts, &dir)?;
            println!("{table}");
            println!(
                "wrote {} (tension.csv, tension.png, summary.txt, series.pvd)",
                dir.display()
            );
            Ok(())
        }
        Command::Sliding {
            angle,
            shapes,
            seed,
            out,
            force,
        } => {
            if angle.is_nan() || angle <= 0.0 || angle >= 89.0 {
                anyhow::bail!("--angle must be between 0 and 89 degrees, got {angle}");
            }
            if shapes == 0 {
                anyhow::bail!("--shapes must be at least 1");
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("runs/sliding"));
            driver::prepare_dir(&dir, force)?;
            let o = sandrubber::scenario::sliding::Options {
                angle_deg: angle,
                ..Default::default()
            };
            let t = sandrubber::scenario::sliding::run(&o, shapes, seed, &dir)?;
            println!("{t}");
            println!(
                "wrote {} (sliding.csv, sliding.png, summary.txt, series.pvd)",
                dir.display()
            );
            Ok(())
        }
        Command::Collapse {
            mu,
            spheres,
            seed,
            out,
            force,
        } => {
            if !mu.is_finite() || mu < 0.0 {
                anyhow::bail!("--mu must be ≥ 0, got {mu}");
            }
            if !(50..=20_000).contains(&spheres) {
                anyhow::bail!("--spheres must be between 50 and 20000, got {spheres}");
            }
            let dir = out.unwrap_or_else(|| PathBuf::from("runs/collapse"));
            driver::prepare_dir(&dir, force)?;
            let o = sandrubber::scenario::collapse::Options {
                mu,
                spheres,
                seed,
                ..Default::default()
            };
            let t = sandrubber::scenario::collapse::run(&o, &dir)?;
            println!("{t}");
            println!(
                "wrote {} (profile.csv, collapse.png, summary.txt, series.pvd)",
                dir.display()
            );
            Ok(())
        }
        Command::YadeMeasurement { mu_r, seeds, out } => {
            use sandrubber::harness::yade_measurement;
            let opts = yade_measurement::Options {
                out: out.clone(),
                mu_r,
                seeds,
            };
            let text = yade_measurement::make(&opts, &mut |l| eprintln!("{l}"))?;
            print!("{text}");
            println!("wrote {}", out.display());
            Ok(())
        }
        Command::Crosscheck {
            cases,
            all,
            live,
            write_reference,
            list,
            out,
            reference,
            jobs,
        } => {
            use sandrubber::harness;
            if list {
                print!("{}", harness::list());
                return Ok(());
            }
            let out = out.context("--out DIR is required")?;
            let opts = harness::Options {
                cases,
                all,
                live: if live {
                    vec![harness::cases::Code::Yade, harness::cases::Code::Liggghts]
                } else {
                    Vec::new()
                },
                write_reference,
                out: out.clone(),
                reference_dir: reference.unwrap_or_else(harness::default_reference_dir),
                artefacts: true,
                jobs: jobs.map(usize::from),
            };
            harness::select(&opts.cases, opts.all)?;
            println!("{}\n", harness::RELATIVE);
            let reports = harness::crosscheck(&opts, &mut |l| eprintln!("{l}"))?;
            let mut failed = Vec::new();
            for r in &reports {
                println!("{}", r.text(harness::compare::sci, true));
                if !r.passed() {
                    failed.push(r.id.clone());
                }
            }
            println!(
                "wrote {} (summary.txt, per case: state.json, histories, plots/, VTK)",
                out.display()
            );
            if !failed.is_empty() {
                anyhow::bail!(
                    "{} of {} case(s) failed: {}",
                    failed.len(),
                    reports.len(),
                    failed.join(", ")
                );
            }
            Ok(())
        }
        Command::Shapes {
            stl,
            procedural,
            seed,
            ratio,
            distance,
            scale,
            cache,
            no_cache,
            threads,
            out,
        } => {
            use sandrubber::shape::{command, ShapeSource};
            let source = if stl.is_empty() {
                ShapeSource::Procedural {
                    count: procedural.unwrap_or(20),
                    seed,
                }
            } else {
                ShapeSource::Stl { files: stl, scale }
            };
            let opts = command::Options {
                source,
                ratio,
                distance,
                cache_dir: (!no_cache).then_some(cache),
                out: out.clone(),
            };
            let (pool, n) = pool(threads)?;
            let report = pool.install(|| command::run(&opts))?;
            print!("{}", report.table);
            println!(
                "templates in {:.2} s on {n} thread(s); wrote {} (shapes.csv, templates.json, \
                 shapes.pvd, meshes.vtp, clumps.vtu, sphere_counts.png)",
                report.library_seconds,
                out.display()
            );
            Ok(())
        }
        Command::Bench {
            scenario,
            spheres,
            steps,
            yade_steps,
            threads,
            ours_only,
            cache,
            no_cache,
            repeat,
            baseline,
            near_fraction,
            no_sphere_orientation,
        } => {
            let mut scenarios = Vec::new();
            for s in &scenario {
                let s = s.trim().to_ascii_uppercase();
                match s.as_str() {
                    "A" | "B" | "C" | "D" | "P" => scenarios.push(s.chars().next().expect("one letter")),
                    _ => anyhow::bail!(
                        "--scenario: expected letters from A, B, C, D, P separated by commas, got '{s}'"
                    ),
                }
            }
            let opts = bench::Options {
                scenarios,
                spheres,
                steps,
                yade_steps,
                threads,
                external: !ours_only,
                cache: (!no_cache).then_some(cache),
                base: PathBuf::from("."),
                repeat: repeat as usize,
                baseline,
                near_fraction,
                sphere_orientation: !no_sphere_orientation,
            };
            let report = bench::run(&opts, &mut |s| eprintln!("{s}"))?;
            println!("{report}");
            Ok(())
        }
    }
}
