//! Runs a loaded scenario into a run folder. The progress display is injected by the caller, so
//! this stays free of terminal handling.

use crate::io::config::Loaded;
use crate::io::output::{self, Manifest, OutputError, RunWriter};
use std::path::Path;

/// Called every so often with `(step, steps, simulated time)`.
pub type Progress<'a> = &'a mut (dyn FnMut(u64, u64, f64) + Send);

/// Summary of a finished run.
#[derive(Debug, Clone)]
pub struct Summary {
    pub steps: u64,
    pub time: f64,
    pub frames: usize,
    pub wall_seconds: f64,
    pub sphere_steps_per_second: f64,
    pub rebuilds: u64,
}

/// The frames to write: every `vtk_every` steps, plus the first and the last.
fn is_frame(step: u64, steps: u64, every: u64) -> bool {
    step == 0 || step + 1 == steps || (every > 0 && step.is_multiple_of(every))
}

/// Name of the checkpoint file in a run folder.
pub const CHECKPOINT: &str = "checkpoint.bin";
const KIND: &str = "run";

/// What a checkpoint of a scenario run holds besides its header: the world at the top of step
/// `k`, the run's length and output settings, and where the writer was.
#[derive(serde::Deserialize)]
struct Saved {
    world: crate::engine::world::World,
    steps: u64,
    output: crate::io::config::Output,
    k: u64,
    writer: output::WriterState,
}

#[derive(serde::Serialize)]
struct SavedRef<'a> {
    world: &'a crate::engine::world::World,
    steps: u64,
    output: &'a crate::io::config::Output,
    k: u64,
    writer: &'a output::WriterState,
}

/// Runs `loaded` and writes its run folder `dir` (which must have been prepared); with
/// `checkpoint_every > 0` the state is saved to `dir/checkpoint.bin` every that many steps.
pub fn run(
    mut loaded: Loaded,
    dir: &Path,
    scenario_name: &str,
    threads: usize,
    checkpoint_every: u64,
    progress: Progress,
) -> Result<Summary, OutputError> {
    let world = &mut loaded.world;
    let manifest = Manifest {
        program: "sandrubber".into(),
        version: env!("CARGO_PKG_VERSION").into(),
        git_commit: option_env!("SANDRUBBER_GIT_COMMIT")
            .unwrap_or("unknown")
            .into(),
        scenario: scenario_name.into(),
        seed: loaded.seed,
        threads,
        dt: world.params.dt,
        dt_critical: loaded.dt_critical,
        steps: loaded.steps,
        started: now_utc(),
    };
    let mut w = RunWriter::create(dir, &manifest, &loaded.text, world)?;
    let header = serde_json::json!({ "scenario": scenario_name, "text": loaded.text });
    let mut frames = 0;
    let secs = steps_loop(
        world,
        &mut w,
        &loaded.output,
        (0, loaded.steps),
        (checkpoint_every, &header),
        dir,
        &mut frames,
        progress,
    )?;
    finish(world, w, (loaded.steps, loaded.steps, secs), frames, dir)
}

/// Continues the run in `dir` from its checkpoint (saving further checkpoints every
/// `checkpoint_every` steps); ends bit-identical to an uninterrupted run.
pub fn resume(
    dir: &Path,
    checkpoint_every: u64,
    progress: Progress,
) -> Result<Summary, anyhow::Error> {
    let path = dir.join(CHECKPOINT);
    if !path.exists() {
        anyhow::bail!(
            "{}: no checkpoint to resume from (a run writes one with --checkpoint-every N)",
            path.display()
        );
    }
    let (header, saved): (_, Saved) = crate::io::checkpoint::read(&path, KIND)?;
    crate::io::atomic::remove_stale_temps(dir);
    crate::io::atomic::remove_stale_temps(&dir.join("vtk"));
    let Saved {
        mut world,
        steps,
        output,
        k,
        writer,
    } = saved;
    let mut w = RunWriter::reopen(dir, &writer)?;
    let mut frames = writer.frame;
    let secs = steps_loop(
        &mut world,
        &mut w,
        &output,
        (k, steps),
        (checkpoint_every, &header.config),
        dir,
        &mut frames,
        progress,
    )?;
    Ok(finish(&world, w, (steps, steps - k, secs), frames, dir)?)
}

/// `(steps of the run, steps timed, seconds)`.
fn finish(
    world: &crate::engine::world::World,
    w: RunWriter,
    (steps, timed, secs): (u64, u64, f64),
    frames: usize,
    dir: &Path,
) -> Result<Summary, OutputError> {
    w.finish()?;
    let ck = dir.join(CHECKPOINT);
    if ck.exists() {
        std::fs::remove_file(&ck).map_err(|source| OutputError::Write { path: ck, source })?;
    }
    Ok(Summary {
        steps,
        time: world.time,
        frames,
        wall_seconds: secs,
        sphere_steps_per_second: (timed as f64 * world.state.spheres.len() as f64) / secs.max(1e-9),
        rebuilds: world.stats.rebuilds,
    })
}

/// Steps `range.0..range.1`, writing history rows, frames and checkpoints.
#[allow(clippy::too_many_arguments)]
fn steps_loop(
    world: &mut crate::engine::world::World,
    w: &mut RunWriter,
    out: &crate::io::config::Output,
    (start, steps): (u64, u64),
    (checkpoint_every, config): (u64, &serde_json::Value),
    dir: &Path,
    frames: &mut usize,
    progress: Progress,
) -> Result<f64, OutputError> {
    let he = out.history_every;
    let t0 = std::time::Instant::now();
    let report_every = (steps / 200).max(1);
    for k in start..steps {
        if checkpoint_every > 0 && k > start && k.is_multiple_of(checkpoint_every) {
            let writer = w.state()?;
            let saved = SavedRef {
                world,
                steps,
                output: out,
                k,
                writer: &writer,
            };
            let stage = format!("step {k}/{steps}");
            crate::io::checkpoint::write(
                &dir.join(CHECKPOINT),
                KIND,
                k,
                &stage,
                world.time,
                config,
                &saved,
            )
            .map_err(|e| OutputError::Write {
                path: dir.join(CHECKPOINT),
                source: std::io::Error::other(e.to_string()),
            })?;
        }
        world.compute_forces();
        if k % he == 0 || k + 1 == steps {
            w.history(world)?;
        }
        if out.vtk && is_frame(k, steps, out.vtk_every) {
            w.frame(world)?;
            *frames += 1;
        }
        world.integrate();
        // Every step of the first 64 (an insertion overlap is still visible then), then every
        // 64: one pass over the spheres, cheap next to 64 steps of contacts.
        if k < 64 || k % 64 == 63 || k + 1 == steps {
            if let Err(b) = crate::engine::health::check(world) {
                // Keep the rows written so far.
                w.state()?;
                return Err(OutputError::BlowUp {
                    dir: dir.to_path_buf(),
                    blowup: Box::new(b),
                });
            }
        }
        if k % report_every == 0 || k + 1 == steps {
            progress(k + 1, steps, world.time);
        }
    }
    Ok(t0.elapsed().as_secs_f64())
}

/// Current UTC time as ISO 8601 (from the system clock; no time-zone database needed).
pub fn now_utc() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.as_secs() as i64)
        .unwrap_or(0);
    let days = secs.div_euclid(86400);
    let rem = secs.rem_euclid(86400);
    // Civil-from-days (Howard Hinnant's algorithm).
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z.rem_euclid(146_097);
    let yoe = (doe - doe / 1460 + doe / 36524 - doe / 146_096) / 365;
    let y = yoe + era * 400;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = if m <= 2 { y + 1 } else { y };
    format!(
        "{y:04}-{m:02}-{d:02}T{:02}:{:02}:{:02}Z",
        rem / 3600,
        (rem / 60) % 60,
        rem % 60
    )
}

pub use output::prepare_dir;
