//! `sandrubber bench`: sphere-steps per second of our engine on 1 and 2 threads, side by side with
//! LIGGGHTS (1 process and `mpirun -np 2`) and YADE (`-j1`, `-j2`) on the same initial states
//! (exported by us), for the scenarios of [`scenarios`]; plus the floor (the bare sphere–sphere
//! contact kernel over the prebuilt list, and the memory traffic per sphere-step estimated from
//! the data layout against a measured copy bandwidth), where the rest of the step goes (stage
//! timers), and the allocations per step in the steady state (counting allocator of [`alloc`]).
//!
//! A ratio is only ever formed between figures measured in the same command, on the same machine.

pub mod alloc;
pub mod external;
pub mod scenarios;

use crate::engine::contacts::{Contribution, Gate};
use crate::engine::world::World;
use crate::physics::bond::parallel_bond::BondState;
use crate::physics::contact::History;
use scenarios::Scenario;
use std::fmt::Write;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone)]
pub struct Options {
    /// Scenario letters, from `A`, `B`, `C`, `D`, `P`.
    pub scenarios: Vec<char>,
    /// Spheres of scenario A.
    pub spheres: usize,
    /// Timed steps of our engine and of LIGGGHTS.
    pub steps: u64,
    /// Timed steps of YADE (slower by an order of magnitude).
    pub yade_steps: u64,
    pub threads: Vec<usize>,
    /// Run LIGGGHTS and YADE where installed and able to express the scenario.
    pub external: bool,
    /// Cache folder of the settled packing of scenario A and of the consolidated specimens of D
    /// and P (`None`: prepare them every time).
    pub cache: Option<PathBuf>,
    /// Folder the shipped presets and materials are read from (scenarios D and P).
    pub base: PathBuf,
    /// Repetitions, interleaved (each figure is the median; ratios are also given per
    /// repetition, measured side by side).
    pub repeat: usize,
    /// Another build of sandrubber (e.g. of the previous commit) timed on the same scenario in
    /// each repetition, right after ours: the ratio of two builds measured side by side, which a
    /// change of the engine needs (two runs minutes apart on a shared machine differ by more
    /// than most optimisations gain).
    pub baseline: Option<PathBuf>,
    /// Width of our near lists as a fraction of the skin (`World::near_fraction`; `None`: the
    /// engine's default, 1: every pair of the Verlet lists). Not passed to a baseline build.
    pub near_fraction: Option<f64>,
    /// Our spherical bodies carry their orientation (`World::sphere_orientation`), as YADE's
    /// do; false: not, as LIGGGHTS' `fix nve/sphere`. No force or motion depends on it. Not
    /// passed to a baseline build.
    pub sphere_orientation: bool,
}

/// Median of `v` (sorted in place).
fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    0.5 * (v[(v.len() - 1) / 2] + v[v.len() / 2])
}

/// `v` as a comma-separated list with `digits` decimals.
fn joined(v: &[f64], digits: usize) -> String {
    v.iter()
        .map(|x| format!("{x:.digits$}"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Our row of the scenario table (what [`parse_baseline`] reads back from a baseline's report).
fn our_row(threads: usize, rate: f64, ratio: &str, cand: f64, touch: f64) -> String {
    format!(
        "{:<26} {:>7} {:>15.3e} {:>14} {:>12.2} {:>12.2}",
        "sandrubber", threads, rate, ratio, cand, touch
    )
}

/// The words before the rate on the kernel-floor line of `threads`.
fn kernel_prefix(threads: usize) -> String {
    format!("{threads} thread(s): kernel floor ")
}

/// The start of the kernel-floor line of `threads` (read back by [`parse_baseline`]).
fn kernel_lead(threads: usize, kernel_rate: f64) -> String {
    format!("{}{kernel_rate:.3e} sphere-steps/s", kernel_prefix(threads))
}

/// The stages' shares of the kernel-floor line (read back by [`parse_baseline`]).
fn stages_text(s: &Stages, servo: bool) -> String {
    let tot = s.total().max(1e-12);
    let pct = |x: f64| 100.0 * x / tot;
    format!(
        "lists {:.1} %, sphere contacts {:.1} %, walls {:.1} %, bonds {:.1} %, sums{} {:.1} %, integration {:.1} %",
        pct(s.lists),
        pct(s.spheres),
        pct(s.walls),
        pct(s.bonds),
        if servo { " + servo" } else { "" },
        pct(s.sums),
        pct(s.integrate),
    )
}

/// The sphere-contact stage's time over the integration's in the same steps.
///
/// Why: the two stages alternate within every step, so a slower or faster minute of a shared
/// host scales both and cancels in the ratio, where it does not cancel in rates timed minutes
/// apart. On scenario A (1 thread) three runs of one build gave 2.01, 1.93 and 2.05 (±3 %),
/// while its full-step rate moved by a factor of 2 over the same half hour. It judges a change
/// of the contact kernel (the integration unchanged) and no other.
fn contacts_per_integration(s: &Stages) -> f64 {
    s.spheres / s.integrate
}

/// The number after `word` in `line` (`word` followed by a space, the number by a space).
fn number_after(line: &str, word: &str) -> Option<f64> {
    let at = line.find(&format!("{word} "))? + word.len() + 1;
    line[at..].split_whitespace().next()?.parse().ok()
}

/// What [`time_baseline`] reads from a baseline build's report for one thread count.
#[derive(Debug, Clone, Copy, PartialEq)]
struct BaselineFigures {
    rate: f64,
    kernel: f64,
    /// [`contacts_per_integration`], from the stages' shares (`None` from a build whose report
    /// has none).
    contacts_per_integration: Option<f64>,
}

/// The baseline build's figures for `threads`, read from its report.
fn parse_baseline(report: &str, threads: usize) -> Option<BaselineFigures> {
    let rate = report.lines().find_map(|l| {
        let mut it = l.split_whitespace();
        (it.next()? == "sandrubber" && it.next()?.parse::<usize>().ok()? == threads)
            .then(|| it.next()?.parse::<f64>().ok())?
    })?;
    let prefix = kernel_prefix(threads);
    let line = report.lines().find_map(|l| l.strip_prefix(&prefix))?;
    let kernel = line.split_whitespace().next()?.parse::<f64>().ok()?;
    let contacts_per_integration = number_after(line, "sphere contacts")
        .zip(number_after(line, "integration"))
        .map(|(c, i)| c / i);
    Some(BaselineFigures {
        rate,
        kernel,
        contacts_per_integration,
    })
}

/// Times the baseline build on scenario `key` with `threads` (its own engine only).
fn time_baseline(
    bin: &Path,
    key: char,
    opts: &Options,
    threads: usize,
) -> anyhow::Result<BaselineFigures> {
    let mut cmd = std::process::Command::new(bin);
    cmd.args(["bench", "--ours-only", "--scenario"])
        .arg(key.to_string())
        .args(["--threads", &threads.to_string()])
        .args(["--steps", &opts.steps.to_string()])
        .args(["--spheres", &opts.spheres.to_string()]);
    match &opts.cache {
        Some(c) => cmd.arg("--cache").arg(c),
        None => cmd.arg("--no-cache"),
    };
    let out = cmd
        .current_dir(&opts.base)
        .output()
        .map_err(|e| anyhow::anyhow!("--baseline {}: cannot run it: {e}", bin.display()))?;
    let text = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        anyhow::bail!(
            "--baseline {}: its bench failed ({}): {}",
            bin.display(),
            out.status,
            String::from_utf8_lossy(&out.stderr)
                .lines()
                .last()
                .unwrap_or("")
        );
    }
    parse_baseline(&text, threads).ok_or_else(|| {
        anyhow::anyhow!(
            "--baseline {}: its report has no rate and kernel floor for {threads} thread(s) (expected a line 'sandrubber {threads} <rate> …' and '{threads} thread(s): kernel floor <rate> …')",
            bin.display()
        )
    })
}

/// Seconds per stage over a run of steps.
#[derive(Debug, Clone, Copy, Default)]
struct Stages {
    lists: f64,
    spheres: f64,
    walls: f64,
    bonds: f64,
    sums: f64,
    integrate: f64,
}

impl Stages {
    fn total(&self) -> f64 {
        self.lists + self.spheres + self.walls + self.bonds + self.sums + self.integrate
    }
}

/// One thread count of our engine on one scenario.
struct OurTiming {
    threads: usize,
    rate: f64,
    kernel_rate: f64,
    stages: Stages,
    stage_steps: u64,
    allocations: Option<(u64, u64)>,
    rebuilds: u64,
    /// Spheres at the edges of the threads' blocks (their sums added from the blocks' spills
    /// after the kernels), of all.
    boundary: (usize, usize),
    /// Near-list builds in the timed steps, and the near list at the end.
    near_builds: u64,
    /// Steps of the timed loop whose list test took the exact pass (see `engine::reach`).
    exact_tests: u64,
    /// Plans of the threads' blocks in the timed steps, and each block's kernel work in the
    /// last step.
    block_plans: u64,
    block_work: Vec<u64>,
    near: crate::engine::world::NearLists,
}

fn time_ours(
    sc: &Scenario,
    steps: u64,
    threads: usize,
    count: bool,
    near_fraction: Option<f64>,
) -> anyhow::Result<OurTiming> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()?;
    let mut w = sc.world.clone();
    if let Some(f) = near_fraction {
        w.near_fraction = f;
    }
    let mut servo = sc.new_servo();
    Ok(pool.install(|| {
        crate::parallel::stepping(|| {
            for _ in 0..20 {
                sc.step(&mut w, &mut servo);
            }
            let (r0, n0, b0) = (w.stats.rebuilds, w.stats.near_builds, w.stats.block_plans);
            let e0 = w.stats.exact_tests;
            let counter = count.then(alloc::Counter::start);
            let t0 = Instant::now();
            for _ in 0..steps {
                sc.step(&mut w, &mut servo);
            }
            let full = t0.elapsed().as_secs_f64();
            let allocations = counter.map(|c| c.stop());
            let rebuilds = w.stats.rebuilds - r0;
            let near_builds = w.stats.near_builds - n0;
            let block_plans = w.stats.block_plans - b0;
            let exact_tests = w.stats.exact_tests - e0;
            // The same stages as World::step, each timed (a clock read costs ~25 ns, a step ms).
            let stage_steps = (steps / 4).max(10);
            let mut st = Stages::default();
            for _ in 0..stage_steps {
                let mut t = Instant::now();
                let mut lap = |acc: &mut f64| {
                    let now = Instant::now();
                    *acc += (now - t).as_secs_f64();
                    t = now;
                };
                w.update_lists();
                lap(&mut st.lists);
                w.sphere_forces();
                lap(&mut st.spheres);
                w.wall_forces();
                lap(&mut st.walls);
                w.bond_forces();
                lap(&mut st.bonds);
                w.sum_forces();
                if let (Some((top, _)), Some(s)) = (sc.servo, servo.as_mut()) {
                    s.apply(&mut w, top);
                }
                lap(&mut st.sums);
                w.integrate();
                lap(&mut st.integrate);
            }
            let kt = Instant::now();
            for _ in 0..stage_steps {
                w.contact_kernel_only();
            }
            let kern = kt.elapsed().as_secs_f64();
            let n = w.state.spheres.len() as f64;
            OurTiming {
                threads,
                rate: n * steps as f64 / full,
                kernel_rate: n * stage_steps as f64 / kern,
                stages: st,
                stage_steps,
                allocations,
                rebuilds,
                boundary: w.boundary_spheres(),
                near_builds,
                exact_tests,
                block_plans,
                block_work: w.block_work().to_vec(),
                near: w.near_lists(),
            }
        })
    }))
}

/// LIGGGHTS on 1 process's rate among external timings, when it ran.
fn liggghts_1p(ext: &[(String, usize, Result<external::ExternalTiming, String>)]) -> Option<f64> {
    ext.iter()
        .find(|(c, t, r)| c == "liggghts" && *t == 1 && r.is_ok())
        .and_then(|(_, _, r)| r.as_ref().ok().map(|e| e.rate()))
}

/// The median-rate timing of each entry over the repetitions (the upper middle one for an even
/// count, so that the figure is a measured run; an entry that failed in any repetition keeps
/// its first failure).
#[allow(clippy::type_complexity)]
fn median_timings(
    mut ext: Vec<Vec<(String, usize, Result<external::ExternalTiming, String>)>>,
    mut ours: Vec<Vec<OurTiming>>,
) -> (
    Vec<(String, usize, Result<external::ExternalTiming, String>)>,
    Vec<OurTiming>,
) {
    let mut e_out = Vec::new();
    if let Some(first) = ext.first() {
        for k in 0..first.len() {
            let mut ok: Vec<(String, usize, Result<external::ExternalTiming, String>)> = Vec::new();
            let mut err = None;
            for r in ext.iter_mut() {
                if k < r.len() {
                    let item = std::mem::replace(&mut r[k], (String::new(), 0, Err(String::new())));
                    if item.2.is_ok() {
                        ok.push(item);
                    } else if err.is_none() {
                        err = Some(item);
                    }
                }
            }
            if let Some(e) = err {
                e_out.push(e);
                continue;
            }
            ok.sort_by(|a, b| {
                let ra = a.2.as_ref().map_or(0.0, |t| t.rate());
                let rb = b.2.as_ref().map_or(0.0, |t| t.rate());
                ra.total_cmp(&rb)
            });
            let mid = ok.len() / 2;
            e_out.push(ok.swap_remove(mid));
        }
    }
    let mut o_out = Vec::new();
    if let Some(first) = ours.first() {
        for _ in 0..first.len() {
            // In order: each repetition's first remaining entry is this thread count's.
            let mut v: Vec<OurTiming> = ours.iter_mut().map(|r| r.remove(0)).collect();
            v.sort_by(|a, b| a.rate.total_cmp(&b.rate));
            let mid = v.len() / 2;
            o_out.push(v.swap_remove(mid));
        }
    }
    (e_out, o_out)
}

/// The report's line on our threading: our `t` threads over our `t0` thread(s) and the machine's
/// ceiling ([`parallel_ceiling`]), one pair per repetition (both measured in it), with their
/// medians, and the share of the available gain our threading turns into speed (from the
/// medians; not stated when the machine offers no gain).
fn threading_line(t: usize, t0: usize, speedups: &[f64], ceilings: &[f64]) -> String {
    let (s, c) = (
        median(&mut speedups.to_vec()),
        median(&mut ceilings.to_vec()),
    );
    let share = if c > 1.05 {
        format!(
            "our threading turns {:.0} % of the available gain into speed",
            100.0 * (s - 1.0).max(0.0) / (c - 1.0)
        )
    } else {
        "this machine offers no parallel gain".into()
    };
    let what =
        format!("machine ceiling ({t} independent 1-thread copies at once, summed / one alone)");
    if speedups.len() == 1 && ceilings.len() == 1 {
        format!("our {t} threads / our {t0} thread: {s:.2}; {what}: {c:.2}; {share}")
    } else {
        format!(
            "our {t} threads / our {t0} thread, side by side in each of {} repetitions: {} (median {s:.2}); {what} in each: {} (median {c:.2}); {share}",
            speedups.len(),
            joined(speedups, 2),
            joined(ceilings, 2),
        )
    }
}

/// The machine's own parallel ceiling for this scenario: `copies` independent copies of the
/// 1-thread step run at once, each on its own world in its own 1-thread pool (nothing shared,
/// no synchronisation); their summed sphere-steps/s over one copy's alone. On a machine whose
/// cores are real and idle this is ≈ `copies`; on a virtual machine whose vCPUs share a
/// physical core, or whose host is busy, it is lower, and no threading of one run can beat it.
fn parallel_ceiling(sc: &Scenario, steps: u64, copies: usize) -> anyhow::Result<f64> {
    let one = |w: &mut World| -> f64 {
        let mut servo = sc.new_servo();
        for _ in 0..20 {
            sc.step(w, &mut servo);
        }
        let t0 = Instant::now();
        for _ in 0..steps {
            sc.step(w, &mut servo);
        }
        w.state.spheres.len() as f64 * steps as f64 / t0.elapsed().as_secs_f64()
    };
    let pool = |_: usize| rayon::ThreadPoolBuilder::new().num_threads(1).build();
    let alone = {
        let p = pool(0)?;
        let mut w = sc.world.clone();
        p.install(|| one(&mut w))
    };
    let pools = (0..copies).map(pool).collect::<Result<Vec<_>, _>>()?;
    let mut worlds: Vec<World> = (0..copies).map(|_| sc.world.clone()).collect();
    let together: f64 = std::thread::scope(|s| {
        let hs: Vec<_> = pools
            .iter()
            .zip(worlds.iter_mut())
            .map(|(p, w)| s.spawn(|| p.install(|| one(w))))
            .collect();
        hs.into_iter().map(|h| h.join().unwrap_or(0.0)).sum()
    });
    Ok(together / alone)
}

/// Bytes read and written per step, from the data layout (each array element touched once per
/// step where it is used; gathers of neighbour data assumed to hit the cache).
fn traffic(w: &World) -> (f64, String) {
    use std::mem::size_of;
    let ns = w.state.spheres.len() as f64;
    let nb = w.state.bodies.len() as f64;
    let pairs = w.contacts.len() as f64;
    let touching = w.contacts.active() as f64;
    let wpairs = w.wall_contacts.len() as f64;
    let wtouching = w.wall_contacts.active() as f64;
    let bonds = w.bonds.pairs.len() as f64;
    let (g, h, c, bs) = (
        size_of::<Gate>() as f64,
        size_of::<History>() as f64,
        size_of::<Contribution>() as f64,
        size_of::<BondState>() as f64,
    );
    let v3 = 24.0;
    // Contact kernel: per candidate pair the pair and its gate (read); if touching its gate
    // written back, its history read and written back and its output written (a pair leaving
    // contact, a few per step, is left out; the rolling moment, read only by a law with rolling
    // resistance, which no bench scenario has, too); per sphere the gathered position, velocity,
    // radius, body, material and the body's ω.
    let kernel =
        pairs * (8.0 + g) + touching * (g + 2.0 * h + c) + ns * (v3 + v3 + 8.0 + 4.0 + 2.0 + v3);
    let walls = wpairs * (8.0 + g) + wtouching * (g + 2.0 * h + c);
    let bond = bonds * (8.0 + 2.0 * bs + c);
    // Sums, as one thread makes them (in the kernels, see `World::sphere_forces`): each sphere's
    // force and torque zeroed before the kernel and read by the body sums, the bodies' sums
    // written; the additions in the kernel go to those same 48 B per sphere, held in cache
    // while the list streams past (the spheres' sums of A are 0.96 MB, inside one core's L2),
    // so they are not counted again. On several threads the spheres at the edges of the
    // threads' blocks also gather their index entries (4 B) and live flags (1 B) and the
    // outputs of their touching pairs; those are left out here.
    let sums = ns * (2.0 * v3 + 2.0 * v3) + nb * 2.0 * v3;
    // Integration: per body pos, vel, ω, L, q read and written, mass, inertia, flags, F, T read,
    // kinetic energy written; then every sphere placed (body pose read, local read, pos and vel
    // written) and the rebuild check (pos and the build-time pos read).
    let integ = nb * (2.0 * (4.0 * v3 + 32.0) + 8.0 + v3 + 2.0 + 2.0 * v3 + 16.0 + 8.0)
        + ns * (4.0 + v3 + 2.0 * v3 + 2.0 * v3);
    let total = kernel + walls + bond + sums + integ;
    let text = format!(
        "memory traffic per sphere-step (data layout): {:.0} B in all = kernel {:.0} + walls {:.0} + bonds {:.0} + sums {:.0} + integration {:.0} (gate {g:.0} B, History {h:.0} B, Contribution {c:.0} B per pair; {:.2} candidate and {:.2} touching pairs per sphere)",
        total / ns,
        kernel / ns,
        walls / ns,
        bond / ns,
        sums / ns,
        integ / ns,
        pairs / ns,
        touching / ns
    );
    (total / ns, text)
}

/// Copy bandwidth of this machine, bytes/s (read + write of a 128 MiB buffer, best of 3).
fn copy_bandwidth() -> f64 {
    let n = 16 << 20; // f64s
    let a = vec![1.0f64; n];
    let mut b = vec![0.0f64; n];
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        b.copy_from_slice(&a);
        std::hint::black_box(&mut b);
        best = best.min(t.elapsed().as_secs_f64());
    }
    2.0 * 8.0 * n as f64 / best
}

fn external_name(code: &str, threads: usize) -> String {
    match code {
        "liggghts" if threads > 1 => format!("LIGGGHTS (mpirun -np {threads})"),
        "liggghts" => "LIGGGHTS".into(),
        _ => format!("YADE (-j{threads})"),
    }
}

/// Builds the scenario of letter `key`.
fn build(key: char, opts: &Options, log: &mut dyn FnMut(String)) -> anyhow::Result<Scenario> {
    Ok(match key {
        'A' => {
            let world = scenarios::packing(opts.spheres, opts.cache.as_deref(), log);
            Scenario {
                key,
                title: format!(
                    "A: settled packing, {} spheres r = 0.5 mm, kn = 1e4 N/m, μ = 0.5, damping 0.7, dt = 1e-6 s, skin 0.5 mm",
                    world.state.spheres.len()
                ),
                world,
                servo: None,
                dt_bound: None,
            }
        }
        'B' => Scenario {
            key,
            title: "B: 1,000 clumps of 25 spheres settling (after 45 ms of fall), dt = 1e-6 s"
                .into(),
            world: scenarios::clumps(1000),
            servo: None,
            dt_bound: None,
        },
        'C' => Scenario {
            key,
            title:
                "C: 1,000 seven-sphere bonded fibres settling (after 45 ms of fall), dt = 1e-6 s"
                    .into(),
            world: scenarios::fibres(1000),
            servo: None,
            dt_bound: None,
        },
        'D' | 'P' => {
            let (text, what) = match key {
                'D' => (scenarios::MINI_SHEAR, "mini direct shear"),
                _ => (
                    scenarios::PAPER_TENTH,
                    "the paper specimen at a tenth of its volume (32.5 × 9.3 mm, paper grains, mass scaling 100)",
                ),
            };
            scenarios::shear_step(key, text, what, &opts.base, opts.cache.as_deref(), log)?
        }
        other => anyhow::bail!("unknown scenario '{other}': expected letters from A, B, C, D, P"),
    })
}

/// Runs the benchmark and returns the report.
/// What the ratios to `--baseline` include besides the two builds: the switches given to ours
/// only (`--no-sphere-orientation`, `--near-fraction`), which the baseline runs without. A
/// comparison of two builds must give neither, or the ratio measures the switch as well (with
/// the orientation off, A's step was ~1.15 × with it).
fn baseline_caveat(opts: &Options) -> String {
    let mut only_ours = Vec::new();
    if !opts.sphere_orientation {
        only_ours.push("without the spheres' orientation");
    }
    if opts.near_fraction.is_some() {
        only_ours.push("with the near fraction given");
    }
    if only_ours.is_empty() {
        return String::new();
    }
    format!(
        "; NOTE: this build ran {} and the baseline did not, so the ratios include that switch (compare two builds without it)",
        only_ours.join(" and ")
    )
}

pub fn run(opts: &Options, log: &mut dyn FnMut(String)) -> anyhow::Result<String> {
    if opts.spheres < 10 || opts.steps == 0 || opts.threads.is_empty() || opts.threads.contains(&0)
    {
        anyhow::bail!("bench needs --spheres ≥ 10, --steps ≥ 1 and thread counts ≥ 1");
    }
    let mut rep = String::new();
    let counting = alloc::installed();
    let have_l = opts.external && ext_available(crate::harness::cases::Code::Liggghts);
    let have_y = opts.external && ext_available(crate::harness::cases::Code::Yade);
    let have_mpi = have_l && external::mpirun_available();
    if opts.external && !have_l {
        writeln!(
            rep,
            "LIGGGHTS is not installed (no `liggghts` on the PATH): not timed"
        )
        .ok();
    }
    if opts.external && !have_y {
        writeln!(
            rep,
            "YADE is not installed (no `yade` on the PATH): not timed"
        )
        .ok();
    }
    if have_l && !have_mpi {
        writeln!(rep, "mpirun is not available: LIGGGHTS on 1 process only").ok();
    }
    let bw = copy_bandwidth();
    writeln!(
        rep,
        "machine: copy bandwidth {:.1} GB/s; load average at start {}",
        bw / 1e9,
        load_average()
    )
    .ok();
    let mut paper_rates: Option<PaperRates> = None;
    for &key in &opts.scenarios {
        let mut sc = build(key, opts, log)?;
        sc.world.sphere_orientation = opts.sphere_orientation;
        let n = sc.world.state.spheres.len();
        let mut probe = sc.world.clone();
        probe.compute_forces();
        let cand = probe.contacts.len() as f64 / n as f64;
        let touch = probe.contact_count() as f64 / n as f64;
        writeln!(rep, "\nscenario {}", sc.title).ok();
        if !opts.sphere_orientation {
            writeln!(
                rep,
                "ours without the spheres' orientation (--no-sphere-orientation: as LIGGGHTS' nve/sphere; YADE carries it; every force and motion the same bit for bit)"
            )
            .ok();
        }
        // External codes first, ours right after, so all figures of one repetition share the
        // same minute; `repeat` repetitions, interleaved, and each figure is the median over
        // them (a shared machine's speed drifts by tens of % within minutes).
        type Ext = Vec<(String, usize, Result<external::ExternalTiming, String>)>;
        let mut reps_ext: Vec<Ext> = Vec::new();
        let mut reps_ours: Vec<Vec<OurTiming>> = Vec::new();
        // Per repetition and thread count: the baseline build's figures.
        let mut reps_base: Vec<Vec<BaselineFigures>> = Vec::new();
        // Per repetition: the machine's parallel ceiling (with two or more thread counts).
        let mut reps_ceiling: Vec<f64> = Vec::new();
        for r in 0..opts.repeat.max(1) {
            let tag = if opts.repeat > 1 {
                format!(" (repetition {}/{})", r + 1, opts.repeat)
            } else {
                String::new()
            };
            let mut ext: Ext = Vec::new();
            if have_l {
                for &t in &opts.threads {
                    if t > 1 && !have_mpi {
                        continue;
                    }
                    log(format!("scenario {key}: LIGGGHTS on {t} process(es){tag}"));
                    ext.push((
                        "liggghts".into(),
                        t,
                        external::liggghts(&sc.world, opts.steps, 20, t),
                    ));
                    if matches!(ext.last(), Some((_, _, Err(_)))) {
                        break;
                    }
                }
            }
            if have_y {
                for &t in &opts.threads {
                    log(format!("scenario {key}: YADE -j{t}{tag}"));
                    ext.push((
                        "yade".into(),
                        t,
                        external::yade(&sc.world, key, opts.yade_steps, 20, t),
                    ));
                    if matches!(ext.last(), Some((_, _, Err(_)))) {
                        break;
                    }
                }
            }
            let mut ours = Vec::new();
            let mut base = Vec::new();
            for &t in &opts.threads {
                log(format!("scenario {key}: ours on {t} thread(s){tag}"));
                ours.push(time_ours(&sc, opts.steps, t, counting, opts.near_fraction)?);
                if let Some(bin) = &opts.baseline {
                    log(format!(
                        "scenario {key}: baseline {} on {t} thread(s){tag}",
                        bin.display()
                    ));
                    base.push(time_baseline(bin, key, opts, t)?);
                }
            }
            // The machine's ceiling in the same repetition, so that each of our thread ratios
            // stands next to the ceiling of the same minutes.
            if opts.threads.len() > 1 {
                let t = opts.threads[1];
                log(format!(
                    "scenario {key}: {t} independent 1-thread copies at once (the machine's ceiling){tag}"
                ));
                reps_ceiling.push(parallel_ceiling(&sc, opts.steps, t)?);
            }
            reps_base.push(base);
            reps_ext.push(ext);
            reps_ours.push(ours);
        }
        // Per repetition, the ratios measured side by side: ours (each thread count) over
        // LIGGGHTS 1 process.
        let side_by_side: Vec<Vec<f64>> = reps_ext
            .iter()
            .zip(&reps_ours)
            .filter_map(|(e, o)| {
                let l = liggghts_1p(e)?;
                Some(o.iter().map(|x| x.rate / l).collect())
            })
            .collect();
        let mut baseline_lines = Vec::new();
        if let Some(bin) = &opts.baseline {
            for (k, &t) in opts.threads.iter().enumerate() {
                let full: Vec<f64> = (0..reps_base.len())
                    .map(|r| reps_ours[r][k].rate / reps_base[r][k].rate)
                    .collect();
                let kern: Vec<f64> = (0..reps_base.len())
                    .map(|r| reps_ours[r][k].kernel_rate / reps_base[r][k].kernel)
                    .collect();
                // Baseline over this build: above 1 where this build's sphere contacts take
                // less time against the same integration.
                let shares: Option<Vec<f64>> = (0..reps_base.len())
                    .map(|r| {
                        let ours = contacts_per_integration(&reps_ours[r][k].stages);
                        Some(reps_base[r][k].contacts_per_integration? / ours)
                    })
                    .collect();
                let shares = match shares {
                    Some(v) => format!(
                        ", sphere contacts against the integration of the same steps {} (median {:.3}; host drift cancels in it: it judges a change of the kernel with the integration unchanged)",
                        joined(&v, 3),
                        median(&mut v.clone())
                    ),
                    None => String::new(),
                };
                baseline_lines.push(format!(
                    "this build / baseline {} on {t} thread(s), side by side in each of {} repetitions: full step {} (median {:.3}), kernel {} (median {:.3}){shares}{}",
                    bin.display(),
                    reps_base.len(),
                    joined(&full, 3),
                    median(&mut full.clone()),
                    joined(&kern, 3),
                    median(&mut kern.clone()),
                    baseline_caveat(opts),
                ));
            }
        }
        // Each repetition's ratio of our first two thread counts, both timed in it.
        let speedups: Vec<f64> = reps_ours
            .iter()
            .filter(|o| o.len() > 1)
            .map(|o| o[1].rate / o[0].rate)
            .collect();
        let (ext, ours) = median_timings(reps_ext, reps_ours);
        let l1 = liggghts_1p(&ext);
        let ratio = |x: f64| l1.map_or("—".to_string(), |l| format!("{:.2}", x / l));
        writeln!(
            rep,
            "{:<26} {:>7} {:>15} {:>14} {:>12} {:>12}",
            "code", "threads", "sphere-steps/s", "/ LIGGGHTS 1p", "pairs/sph", "contacts/sph"
        )
        .ok();
        for o in &ours {
            writeln!(
                rep,
                "{}",
                our_row(o.threads, o.rate, &ratio(o.rate), cand, touch)
            )
            .ok();
        }
        let opt = |x: Option<f64>| x.map_or("—".to_string(), |v| format!("{v:.2}"));
        for (code, t, r) in &ext {
            match r {
                Ok(e) => writeln!(
                    rep,
                    "{:<26} {:>7} {:>15.3e} {:>14} {:>12} {:>12}",
                    external_name(code, *t),
                    t,
                    e.rate(),
                    ratio(e.rate()),
                    opt(e.candidates_per_sphere),
                    opt(e.contacts_per_sphere)
                ),
                Err(m) => {
                    log(format!("{} -j/-np {t}: {m}", external_name(code, *t)));
                    writeln!(
                        rep,
                        "{:<26} {:>7} not run: {}",
                        external_name(code, *t),
                        t,
                        m.lines()
                            .rev()
                            .find(|l| l.contains("sandrubber_yade: error") || l.contains("rror"))
                            .or(m.lines().next())
                            .unwrap_or("")
                    )
                }
            }
            .ok();
        }
        if side_by_side.len() > 1 {
            for (k, o) in ours.iter().enumerate() {
                let mut v: Vec<f64> = side_by_side.iter().map(|r| r[k]).collect();
                v.sort_by(f64::total_cmp);
                writeln!(
                    rep,
                    "ours {} thread(s) / LIGGGHTS 1p, measured side by side in each of {} repetitions: {} (median {:.2})",
                    o.threads,
                    v.len(),
                    joined(&v, 2),
                    median(&mut v)
                )
                .ok();
            }
        }
        for l in &baseline_lines {
            writeln!(rep, "{l}").ok();
        }
        if ours.len() > 1 {
            writeln!(
                rep,
                "{}",
                threading_line(ours[1].threads, ours[0].threads, &speedups, &reps_ceiling)
            )
            .ok();
        }
        let mem = memory_bytes(&probe) as f64 / n as f64;
        writeln!(rep, "memory held by the world: {mem:.0} B per sphere").ok();
        // The paper-scale estimate takes P's speed and memory (paper grains, dense) when P ran,
        // else D's (the mini specimen's coarser grains: fewer spheres per grain).
        if key == 'P' || (key == 'D' && !matches!(paper_rates, Some(PaperRates { key: 'P', .. }))) {
            // How much longer a step `run.dt_rule = "contacts"` would take on this dense
            // specimen than the bound's (mass scaling changes both alike).
            let contacts = sc
                .dt_bound
                .zip(crate::engine::timestep::of_contacts(&probe));
            if let Some((bound, c)) = contacts {
                writeln!(
                    rep,
                    "critical time step: {:.3e} s from the contacts touching now (body {}, {} contacts on {} member spheres, its {}), {:.2} × the bound's {bound:.3e} s",
                    c.dt,
                    c.body,
                    c.contacts,
                    c.members,
                    if c.rotation { "rotation" } else { "translation" },
                    c.dt / bound
                )
                .ok();
            }
            paper_rates = Some(PaperRates {
                key,
                rates: ours.iter().map(|o| (o.threads, o.rate)).collect(),
                bytes_per_sphere: mem,
                contact_ratio: contacts.map(|(bound, c)| (c.dt / bound).max(1.0)),
            });
        }
        let (bytes, text) = traffic(&probe);
        writeln!(rep, "{text}").ok();
        for o in &ours {
            let s = &o.stages;
            let tot = s.total().max(1e-12);
            writeln!(
                rep,
                "{}, full step / kernel = {:.2}; traffic floor at the copy bandwidth {:.3e}; stages over {} steps: {} (timed loop {:.3e} sphere-steps/s); sums made in the kernels for all but {} of {} spheres (at the edges of the threads' blocks, added from the blocks' spills); {} list rebuilds in the {} timed steps, {} list tests by the exact pass over the spheres (the others by the bodies' bound); near lists: {:.2} sphere pairs per sphere visited by the kernel ({}), {} near builds; {} plans of the threads' blocks, kernel work per block {} (visited pairs + {} × touching ones); allocations: {}",
                kernel_lead(o.threads, o.kernel_rate),
                o.kernel_rate / o.rate,
                bw / bytes,
                o.stage_steps,
                stages_text(s, sc.servo.is_some()),
                n as f64 * o.stage_steps as f64 / tot,
                o.boundary.0,
                o.boundary.1,
                o.rebuilds,
                opts.steps,
                o.exact_tests,
                o.near.pairs as f64 / n as f64,
                if o.near.all_until_rebuild {
                    "every pair: the last near lists did not last long enough to pay".into()
                } else if o.near.margin.is_finite() {
                    format!("pairs within {:.3} mm of touching", o.near.margin * 1e3)
                } else {
                    "off: every pair of the Verlet list".into()
                },
                o.near_builds,
                o.block_plans,
                o.block_work
                    .iter()
                    .map(|w| w.to_string())
                    .collect::<Vec<_>>()
                    .join(" / "),
                crate::engine::contacts::Blocks::TOUCH_COST,
                match o.allocations {
                    Some((a, b)) => format!(
                        "{:.3} per step ({} in {} steps, {} bytes)",
                        a as f64 / opts.steps as f64,
                        a,
                        opts.steps,
                        b
                    ),
                    None => "not counted (counting allocator not installed)".into(),
                }
            )
            .ok();
        }
    }
    if let Some(p) = paper_rates {
        log("paper preset: building its first layer for the step counts".into());
        match paper_at(&opts.base, &p) {
            Ok(t) => writeln!(rep, "\n{t}").ok(),
            Err(e) => writeln!(rep, "\npaper preset: not estimated: {e}").ok(),
        };
    }
    writeln!(rep, "\nload average at the end {}", load_average()).ok();
    Ok(rep)
}

/// Heap bytes held by `w` (array lengths × element sizes; capacity slack left out).
pub fn memory_bytes(w: &World) -> usize {
    use std::mem::size_of_val;
    let sp = &w.state.spheres;
    let bd = &w.state.bodies;
    let spheres = size_of_val(&sp.pos[..])
        + size_of_val(&sp.vel[..])
        + size_of_val(&sp.radius[..])
        + size_of_val(&sp.body[..])
        + size_of_val(&sp.local[..])
        + size_of_val(&sp.material[..])
        + size_of_val(&sp.force[..])
        + size_of_val(&sp.torque[..])
        + size_of_val(&sp.pos[..]); // the positions at the last list build
    let bodies = size_of_val(&bd.pos[..]) * 7
        + size_of_val(&bd.ori[..])
        + size_of_val(&bd.mass[..])
        + size_of_val(&bd.aspherical[..])
        + size_of_val(&bd.blocked[..])
        + size_of_val(&bd.members[..])
        + bd.len() * std::mem::size_of::<crate::engine::integrate::KineticEnergy>();
    let lists = |l: &crate::engine::contacts::PairList| {
        size_of_val(&l.pairs[..])
            + size_of_val(l.gates())
            + size_of_val(&l.hist[..])
            + size_of_val(&l.rolling[..])
            + size_of_val(&l.out[..])
    };
    // The per-sphere index: one u32 per entry (two per pair) plus the starts.
    let index = 4 * (2 * w.contacts.len() + w.wall_contacts.len() + 2 * w.bonds.pairs.len())
        + 3 * 4 * (sp.len() + 1);
    let bonds = size_of_val(&w.bonds.pairs[..])
        + size_of_val(&w.bonds.state[..])
        + size_of_val(&w.bonds.out[..]);
    spheres
        + bodies
        + lists(&w.contacts)
        + lists(&w.wall_contacts)
        + index
        + bonds
        + w.workspace_bytes()
}

/// What the paper-scale estimate takes from a dense shear scenario (P, else D).
struct PaperRates {
    key: char,
    /// Sphere-steps per second per thread count.
    rates: Vec<(usize, f64)>,
    bytes_per_sphere: f64,
    /// The contacts' critical step over the bound's on its specimen (at least 1).
    contact_ratio: Option<f64>,
}

/// The paper preset's run time at a measured speed: sphere count and step counts from
/// [`crate::scenario::shear::estimate`], speed `rate` (sphere-steps/s) and memory per sphere from
/// scenario `key`: P, the paper specimen at a tenth of its volume (its grains, dense, under the
/// servo), or D, the dense consolidated mini specimen (same materials and laws, coarser grains);
/// either has the contacts per sphere of a dense specimen, unlike the loose first layer the
/// estimate times.
fn paper_at(base: &std::path::Path, p: &PaperRates) -> anyhow::Result<String> {
    let PaperRates {
        key,
        ref rates,
        bytes_per_sphere,
        contact_ratio,
    } = *p;
    use crate::scenario::shear::{self, config as sc};
    let mut out = String::new();
    let mut cfg = sc::from_str("preset = \"paper\"\n", "(preset paper)")?;
    let materials = crate::io::config::materials("table1", base)?;
    let shapes = shear::grain_shapes(&cfg, base).map_err(|e| anyhow::anyhow!(e))?;
    // Real masses, then the explicit mass scaling the README offers for this preset (its
    // inertial number then equals the mini preset's unscaled one): the speed per sphere-step
    // is the same; the plate travel and the shear take √100 = 10 times fewer steps, the
    // settling stages as many.
    for scaling in [1.0, 100.0] {
        cfg.run.mass_scaling = scaling;
        let e = shear::estimate(&cfg, &shapes, &materials).map_err(|e| anyhow::anyhow!(e))?;
        let steps = e.preparation_steps + e.consolidation_steps + e.shear_steps;
        let _ = writeln!(
            out,
            "paper preset, run.mass_scaling = {scaling}: {} spheres ({} grains, {} fibres); dt {:.3e} s, set by {}; steps: preparation ≤ {}, consolidation ≤ {}, shear {} ({} in all); world arrays at scenario {key}'s {:.0} B/sphere → {:.2} GB (a run's peak with its outputs is several times that: README)",
            e.spheres, e.grains, e.fibres, e.dt, e.dt_set_by, e.preparation_steps, e.consolidation_steps,
            e.shear_steps, steps, bytes_per_sphere, bytes_per_sphere * e.spheres as f64 / 1e9
        );
        for &(t, r) in rates {
            let h = e.sphere_steps / r / 3600.0;
            let hs = e.spheres as f64 * e.shear_steps as f64 / r / 3600.0;
            let _ = writeln!(
                out,
                "  at scenario {key}'s {:.3e} sphere-steps/s on {t} thread(s): {:.1} h in all, of which the shear {:.1} h (target < 24 h on 2 cores: {})",
                r, h, hs, if h < 24.0 { "met" } else { "not met" }
            );
        }
        // `run.dt_rule = "contacts"`: the preparation at the bound's step, consolidation and
        // shear at `ratio` × it, the ratio of scenario `key`'s dense specimen.
        if let Some(ratio) = contact_ratio {
            let later = (e.consolidation_steps + e.shear_steps) as f64;
            let sphere_steps = e.sphere_steps - later * e.spheres as f64 * (1.0 - 1.0 / ratio);
            let _ = writeln!(
                out,
                "  with run.dt_rule = \"contacts\" (consolidation and shear at {ratio:.2} × the step, the ratio on scenario {key}'s specimen): consolidation ≤ {:.0}, shear {:.0} steps",
                e.consolidation_steps as f64 / ratio,
                e.shear_steps as f64 / ratio
            );
            for &(t, r) in rates {
                let h = sphere_steps / r / 3600.0;
                let _ = writeln!(
                    out,
                    "    at {:.3e} sphere-steps/s on {t} thread(s): {:.1} h in all, of which the shear {:.1} h (target < 24 h on 2 cores: {})",
                    r,
                    h,
                    e.spheres as f64 * e.shear_steps as f64 / ratio / r / 3600.0,
                    if h < 24.0 { "met" } else { "not met" }
                );
            }
        }
        let _ = writeln!(
            out,
            "  (the loose first layer shear --estimate times runs at {:.3e} sphere-steps/s on the bench's thread count)",
            e.sphere_steps_per_second
        );
    }
    Ok(out)
}

fn ext_available(code: crate::harness::cases::Code) -> bool {
    crate::harness::external::available(code)
}

/// The 1-, 5- and 15-minute load averages (`/proc/loadavg`), or "unknown".
pub fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .ok()
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|| "unknown".into())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The baseline's rate and kernel floor are read back from the lines the report writes for
    /// that thread count (built here by the same functions as in [`run`], so a change of the
    /// report's format that the reader cannot follow fails here), and a report without them is
    /// an error, not a zero.
    #[test]
    fn baseline_figures_are_read_per_thread_count() {
        // Sphere contacts 62 % and integration 31 % of the step, the rest in the other stages
        // ("sums" carries the servo's tag, which the reader must step over).
        let stages = Stages {
            lists: 1.0,
            spheres: 62.0,
            walls: 5.0,
            bonds: 0.0,
            sums: 1.0,
            integrate: 31.0,
        };
        let report = [
            "scenario D: mini direct shear".to_string(),
            our_row(1, 1.227e7, "—", 1.04, 0.58),
            our_row(2, 1.202e7, "0.91", 1.04, 0.58),
            format!(
                "{}, full step / kernel = 2.73; stages over 500 steps: {} (timed loop …",
                kernel_lead(1, 3.028e7),
                stages_text(&stages, true)
            ),
            format!("{}, full step / kernel = 4.59; …", kernel_lead(2, 5.512e7)),
        ]
        .join("\n");
        let one = parse_baseline(&report, 1).unwrap();
        assert_eq!((one.rate, one.kernel), (1.227e7, 3.028e7));
        // The shares are printed to 0.1 %: 62.0 % and 31.0 % of the total.
        assert_eq!(one.contacts_per_integration, Some(62.0 / 31.0));
        // A report without the stages (an older build) still gives its rates.
        let two = parse_baseline(&report, 2).unwrap();
        assert_eq!(
            (two.rate, two.kernel, two.contacts_per_integration),
            (1.202e7, 5.512e7, None)
        );
        assert_eq!(parse_baseline(&report, 4), None);
        assert_eq!(parse_baseline("no table here", 1), None);
    }

    /// One repetition gives the single figures; several give each repetition's pair and the
    /// medians, and the share of the gain is taken from the medians: (1.80 − 1) / (1.90 − 1).
    #[test]
    fn the_threading_line_pairs_each_repetition_with_its_ceiling() {
        let one = threading_line(2, 1, &[1.5], &[2.0]);
        assert_eq!(
            one,
            "our 2 threads / our 1 thread: 1.50; machine ceiling (2 independent 1-thread copies at once, summed / one alone): 2.00; our threading turns 50 % of the available gain into speed"
        );
        let three = threading_line(2, 1, &[1.7, 1.8, 1.95], &[1.9, 2.0, 1.85]);
        assert!(
            three.contains("in each of 3 repetitions: 1.70, 1.80, 1.95 (median 1.80)")
                && three.contains("in each: 1.90, 2.00, 1.85 (median 1.90)")
                && three.ends_with("turns 89 % of the available gain into speed"),
            "{three}"
        );
        assert!(threading_line(2, 1, &[1.0], &[1.02]).ends_with("offers no parallel gain"));
    }

    #[test]
    fn the_median_of_an_even_count_is_the_mean_of_the_middle_two() {
        assert_eq!(median(&mut [3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&mut [4.0, 1.0, 3.0, 2.0]), 2.5);
    }

    #[test]
    fn a_missing_baseline_binary_is_named_in_the_error() {
        let opts = Options {
            scenarios: vec!['A'],
            spheres: 100,
            steps: 1,
            yade_steps: 1,
            threads: vec![1],
            external: false,
            cache: None,
            base: PathBuf::from("."),
            repeat: 1,
            baseline: None,
            near_fraction: None,
            sphere_orientation: true,
        };
        let bin = Path::new("/nonexistent/sandrubber-baseline");
        let e = time_baseline(bin, 'A', &opts, 1).unwrap_err().to_string();
        assert!(
            e.contains("--baseline") && e.contains("/nonexistent/sandrubber-baseline"),
            "{e}"
        );
        // Without a switch for ours only, the ratio to the baseline carries no note; with one,
        // the note names it.
        assert_eq!(baseline_caveat(&opts), "");
        let off = Options {
            sphere_orientation: false,
            ..opts.clone()
        };
        assert!(baseline_caveat(&off).contains("without the spheres' orientation"));
        let near = Options {
            near_fraction: Some(1.0),
            ..opts
        };
        let note = baseline_caveat(&near);
        assert!(
            note.contains("near fraction") && !note.contains("orientation"),
            "{note}"
        );
    }
}
