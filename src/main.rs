//! The `sandrubber` binary: a thin layer over the library (errors printed once, exit code 2).

mod cli;

use anyhow::{Context, Result};
use clap::Parser;
use cli::{Cli, Command};
use indicatif::{ProgressBar, ProgressStyle};
use sandrubber::{bench, driver, io::config};
use std::path::PathBuf;

fn main() {
    let cli = Cli::parse();
    if let Err(e) = try_main(cli) {
        eprintln!("error: {e:#}");
        std::process::exit(2);
    }
}

fn pool(threads: Option<u16>) -> Result<(rayon::ThreadPool, usize)> {
    let n = threads.map(usize::from).unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let p = rayon::ThreadPoolBuilder::new()
        .num_threads(n)
        .build()
        .context("cannot start the worker threads")?;
    Ok((p, n))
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
            out,
            threads,
            force,
        } => {
            let loaded = config::load(&scenario)?;
            let name = scenario
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_else(|| "run".into());
            let dir = out.unwrap_or_else(|| PathBuf::from("runs").join(&name));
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
            let summary = pool.install(|| driver::run(loaded, &dir, &name, n, &mut cb))?;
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
        Command::Crosscheck {
            cases,
            all,
            live,
            write_reference,
            list,
            out,
            reference,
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
            spheres,
            steps,
            threads,
        } => {
            let report = bench::run(spheres, steps, &threads, &mut |s| eprintln!("{s}"))?;
            println!("{report}");
            Ok(())
        }
    }
}
