//! Command-line interface: parses flags into plain settings; the work is done by the library.

use clap::{Parser, Subcommand};
use std::path::PathBuf;

/// sandrubber — discrete-element modelling of sand–rubber mixtures.
#[derive(Debug, Parser)]
#[command(name = "sandrubber", version, about, long_about = None)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario file and write its run folder (history.csv, VTK series, manifest).
    Run {
        /// Scenario TOML file (not needed with --resume).
        #[arg(required_unless_present = "resume")]
        scenario: Option<PathBuf>,
        /// Save the run state to <run folder>/checkpoint.bin every N steps (0: off).
        #[arg(long, value_name = "N", default_value_t = 0)]
        checkpoint_every: u64,
        /// Continue the run in DIR from its checkpoint.bin; ends bit-identical to an
        /// uninterrupted run.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["scenario", "out", "force"])]
        resume: Option<PathBuf>,
        /// Run folder (default: runs/<scenario name>).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
        /// Replace an existing run folder.
        #[arg(long)]
        force: bool,
    },
    /// Read and validate a scenario file without running it; prints the derived time step.
    Check { scenario: PathBuf },
    /// Uniaxial tension of one rubber fibre: force against elongation, stiffness and apparent
    /// Young's modulus for each treatment of the linear contact between bonded spheres.
    FibreTension {
        /// Target strain of the 4 mm fibre.
        #[arg(long, default_value_t = 0.2)]
        strain: f64,
        /// Pulling speed (m/s).
        #[arg(long, default_value_t = 0.01)]
        velocity: f64,
        /// Run folder (default: runs/fibre-tension).
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replace an existing run folder.
        #[arg(long)]
        force: bool,
    },
    /// Sliding test: lowest particle–block friction that keeps a particle static on a slope, by
    /// bisection, for a set of irregular grains (mean and spread) and a sliding block.
    Sliding {
        /// Slope angle in degrees.
        #[arg(long, default_value_t = 27.5)]
        angle: f64,
        /// Number of grain shapes.
        #[arg(long, default_value_t = 20)]
        shapes: usize,
        /// Seed of the grain shapes.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        force: bool,
    },
    /// Column collapse: a column of spheres released on a frictional floor; the angle of repose
    /// from a line fitted to the heap surface.
    Collapse {
        /// Grain–grain and grain–floor friction.
        #[arg(long, default_value_t = 0.55)]
        mu: f64,
        /// Number of spheres in the column.
        #[arg(long, default_value_t = 800)]
        spheres: usize,
        #[arg(long, default_value_t = 1)]
        seed: u64,
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long)]
        force: bool,
    },
    /// Cross-check against YADE and LIGGGHTS: exports each case's initial state (state.json), runs
    /// our engine and compares its histories with the committed references in reference/<case>/
    /// (or, with --live, with fresh YADE/LIGGGHTS runs). Prints one table per case: max and RMS
    /// difference relative to the reference's largest magnitude, tolerance, pass/fail. Writes
    /// plots, our VTK series and (live) YADE's into DIR/<case>/. Exits 2 if any case fails.
    Crosscheck {
        /// Case ids (see --list); default: every quick case.
        cases: Vec<String>,
        /// Every case, including the statistical ones: the depositions and the mini direct shear (slow
        /// live: ~1 min per seed).
        #[arg(long, conflicts_with = "cases")]
        all: bool,
        /// Run YADE (yade -n -x) and LIGGGHTS in scratch folders instead of reading the committed
        /// references; also reports how far the live result is from the committed one.
        #[arg(long)]
        live: bool,
        /// With --live: store the live results as the committed references (reference/<case>/).
        #[arg(long, requires = "live")]
        write_reference: bool,
        /// List the cases and exit.
        #[arg(long)]
        list: bool,
        /// Output folder.
        #[arg(long, required_unless_present = "list")]
        out: Option<PathBuf>,
        /// Folder of the committed references (default: reference/ of the source tree).
        #[arg(long)]
        reference: Option<PathBuf>,
        /// Runs of a statistical case's seeds at once, ours and with --live the references'
        /// (default: one per core). Each run is single-threaded, and the results do not depend
        /// on it.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=64))]
        jobs: Option<u16>,
    },
    /// A lab measurement made by YADE: cross-check case 9's shear stage (the mini direct shear of
    /// scenarios/shear_case9.toml) run by YADE from our exported specimens with rolling resistance
    /// (PFC rrlinear, μr) on every sand contact, and again with μr = 0; writes measurement.toml +
    /// seed CSVs, without_rolling/, the raw histories and provenance.json into DIR
    /// (reference/mini_shear_rolling to regenerate the committed one). YADE on the PATH; ~1.5 min
    /// of YADE per seed and μr.
    YadeMeasurement {
        /// Rolling friction μr of the measurement.
        #[arg(long, default_value_t = 0.3)]
        mu_r: f64,
        /// Packing seeds of case 9 (the replicates).
        #[arg(long, value_delimiter = ',', default_values_t = [1, 2, 3])]
        seeds: Vec<u64>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// Direct shear of a sand–rubber mixture in the split cylindrical box: 4-layer compaction,
    /// servo-held normal stress, lower ring moved sideways. Default: the mini preset. Writes
    /// shear.csv, summary.txt/json, plots and a VTK series into the run folder.
    Shear {
        /// Run file (TOML; may start from `preset = "mini"|"paper"`).
        config: Option<PathBuf>,
        /// Built-in preset when no file is given.
        #[arg(long, default_value = "mini", value_parser = ["mini", "paper"])]
        preset: String,
        /// Rubber mass fraction (overrides the file), e.g. 0.1.
        #[arg(long)]
        rubber: Option<f64>,
        /// Normal stress (overrides the file), e.g. "100 kPa" or 1e5.
        #[arg(long)]
        stress: Option<String>,
        /// Grain representation: clumps, spheres, spheres_rolling.
        #[arg(long, value_parser = ["clumps", "spheres", "spheres_rolling"])]
        variant: Option<String>,
        /// Seed of the specimen (overrides the file).
        #[arg(long)]
        seed: Option<u64>,
        /// Run folder (default: runs/<name>).
        #[arg(long)]
        out: Option<PathBuf>,
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
        /// Replace an existing run folder.
        #[arg(long)]
        force: bool,
        /// Only print the run-time estimate (printed before every paper-preset run anyway).
        #[arg(long)]
        estimate: bool,
        /// Save the run state to <run folder>/checkpoint.bin every N shear steps, after each
        /// compacted layer and at the start of the shear (overrides run.checkpoint_every; 0: off).
        #[arg(long, value_name = "N")]
        checkpoint_every: Option<u64>,
        /// Continue the run in DIR from its checkpoint.bin, with the configuration stored there;
        /// ends bit-identical to an uninterrupted run.
        #[arg(long, value_name = "DIR", conflicts_with_all = ["config", "rubber", "stress", "variant", "seed", "out", "force", "estimate"])]
        resume: Option<PathBuf>,
    },
    /// Sweep of direct-shear runs over rubber fraction × normal stress × variant (× seed): runs them
    /// one after another into DIR/<run>/, or writes a job file of `sandrubber shear` commands for a
    /// cluster (--jobs-file), and gathers finished runs into DIR/summary.csv and comparison plots
    /// (--collect, also done after running).
    Sweep {
        /// Run file the sweep starts from (default: the preset).
        config: Option<PathBuf>,
        #[arg(long, default_value = "mini", value_parser = ["mini", "paper"])]
        preset: String,
        /// Rubber mass fractions.
        #[arg(long, value_delimiter = ',', default_value = "0,0.1,0.2,0.3,0.4")]
        rubber: Vec<f64>,
        /// Normal stresses (with units, e.g. 50kPa).
        #[arg(long, value_delimiter = ',', default_value = "50 kPa,100 kPa,150 kPa")]
        stress: Vec<String>,
        /// Variants: clumps, spheres, spheres_rolling.
        #[arg(long, value_delimiter = ',', default_value = "clumps")]
        variant: Vec<String>,
        /// Seeds (one run per seed and point).
        #[arg(long, value_delimiter = ',', default_value = "1")]
        seeds: Vec<u64>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
        /// Write the job file here instead of running.
        #[arg(long, conflicts_with = "collect")]
        jobs_file: Option<PathBuf>,
        /// Only gather the finished runs in --out.
        #[arg(long)]
        collect: bool,
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
    },
    /// Sand shapes: bubble-pack STL meshes or procedural grains into clump templates; writes a
    /// table of sphere counts and shape statistics (shapes.csv, also printed), templates.json,
    /// VTK of the meshes and clumps (shapes.pvd) and a sphere-count histogram.
    Shapes {
        /// STL files of grains (ASCII or binary).
        #[arg(long, num_args = 1.., conflicts_with = "procedural")]
        stl: Vec<PathBuf>,
        /// Number of procedural grains (the default source: 20).
        #[arg(long)]
        procedural: Option<usize>,
        /// Seed of the procedural grains.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Smallest over largest sphere radius, (0, 1].
        #[arg(long, default_value_t = 0.55)]
        ratio: f64,
        /// Smoothness angle in degrees, [0, 180); larger gives more spheres.
        #[arg(long, default_value_t = 140.0)]
        distance: f64,
        /// Metres per STL file unit (1e-3: files in millimetres).
        #[arg(long, default_value_t = 1e-3)]
        scale: f64,
        /// Template cache folder.
        #[arg(long, default_value = ".sandrubber-cache")]
        cache: PathBuf,
        /// Do not read or write the cache.
        #[arg(long)]
        no_cache: bool,
        /// Worker threads (default: all cores). Results do not depend on it.
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
        /// Output folder.
        #[arg(long)]
        out: PathBuf,
    },
    /// The effect catalog: every candidate physical effect with its parameter, range, default and
    /// the physics file it switches on; one `[effects]` line of a direct-shear run file turns it on.
    Effects,
    /// Reads a measurement (TOML manifest + CSV) and prints what it holds, in SI; exits 2 with a
    /// message naming the file and the line or field if anything is wrong.
    Measurement {
        /// The manifest (measurement.toml).
        manifest: PathBuf,
    },
    /// A synthetic direct-shear measurement: the model with a hidden effect switched on, on
    /// packing SEED (and further packings with --replicates), with seeded Gaussian noise; writes
    /// DIR/test.csv (+ DIR/rep2.csv, …) + DIR/measurement.toml.
    Synth {
        /// The model's run file (TOML; may start from a preset).
        #[arg(long)]
        config: PathBuf,
        /// The hidden effect, EFFECT=VALUE (e.g. rolling_resistance=0.2, cohesion="20 kPa").
        #[arg(long)]
        hidden: Option<String>,
        /// Standard deviation of the noise on τ (e.g. "2 kPa"; bare numbers in Pa).
        #[arg(long, default_value = "1 kPa")]
        noise: String,
        /// Standard deviation of the noise on the vertical displacement (e.g. "0.002 mm").
        #[arg(long, default_value = "0.002 mm")]
        noise_vertical: String,
        /// Packing seed of the run and seed of the noise.
        #[arg(long, default_value_t = 1)]
        seed: u64,
        /// Specimens tested: packings SEED, SEED+1, …, each with its own noise; the first is
        /// test.csv, the others replicates rep2.csv, rep3.csv, … (as a lab repeats a test).
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u64).range(1..=64))]
        replicates: u64,
        /// Output folder (refused if it exists, unless --force).
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
    },
    /// Compares a direct-shear measurement with the model: runs (or reuses from the cache) the
    /// model set up from the manifest's geometry and material on several packing seeds, and
    /// reports the lab features and the per-phase curve errors against the combined measured and
    /// simulated noise — where the model fails — as a table (stdout, compare.txt, CSV) and an
    /// overlay plot (compare.png).
    Compare {
        /// The measurement manifest(s); with ≥ 3 normal stresses the peak and residual envelopes
        /// (c, φ) are compared too.
        #[arg(required = true)]
        measurement: Vec<PathBuf>,
        /// The model's run file.
        #[arg(long)]
        config: PathBuf,
        /// Packing seeds of the model runs (its noise band).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        /// Output folder (refused if it exists, unless --force).
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
        /// Cache of model runs, keyed by a hash of the run's description and seed.
        #[arg(long, default_value = ".sandrubber-cache")]
        cache: PathBuf,
        /// Do not read or write the cache.
        #[arg(long)]
        no_cache: bool,
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
    },
    /// What is missing from the model: splits the residual between the measurement(s) and the
    /// model into the part re-tuning the model's parameters absorbs and the model-form rest, and
    /// ranks candidate effects by the share of the rest each explains (finite differences on the
    /// same packings), with uncertainties, twins and a "nothing missing" verdict; writes
    /// diagnose.txt/csv/json and the VTK of the baseline and the top candidate side by side.
    Diagnose {
        /// The measurement manifest(s), used jointly (e.g. three normal stresses).
        #[arg(required = true)]
        measurement: Vec<PathBuf>,
        /// The model's run file.
        #[arg(long)]
        config: PathBuf,
        /// Candidate effects (default: every effect of the catalog not already in the model
        /// that has an off value; one that replaces a law, such as hertz_mindlin, cannot be
        /// probed by amount).
        #[arg(long, value_delimiter = ',')]
        candidates: Vec<String>,
        /// Probe values EFFECT=VALUE (default: the middle of the effect's range on its scale);
        /// the lower probe is a third of the way from the effect's off (0, a factor's 1, or a
        /// strength's +∞: three times the probe).
        #[arg(long, value_delimiter = ',')]
        probe: Vec<String>,
        /// Model parameters that re-tuning may change.
        #[arg(
            long,
            value_delimiter = ',',
            default_value = "sand_friction,stiffness_scale"
        )]
        tune: Vec<String>,
        /// Packing seeds (the same for every run: common random numbers).
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        /// Do not write the VTK evidence runs.
        #[arg(long)]
        no_vtk: bool,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
        #[arg(long, default_value = ".sandrubber-cache")]
        cache: PathBuf,
        #[arg(long)]
        no_cache: bool,
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
    },
    /// Fits an added effect's parameter (and named model parameters) to the measurement(s) with
    /// argmin (Brent for one parameter, Nelder–Mead for several); writes calibrate_history.csv/png,
    /// calibrate_overlay.png (before/after) and calibrated.toml.
    Calibrate {
        #[arg(required = true)]
        measurement: Vec<PathBuf>,
        #[arg(long)]
        config: PathBuf,
        /// The effect to add.
        #[arg(long)]
        add: String,
        /// Model parameters fitted with it.
        #[arg(long, value_delimiter = ',')]
        tune: Vec<String>,
        /// Search intervals NAME=LO:HI (default: the effect's range).
        #[arg(long, value_delimiter = ',')]
        bracket: Vec<String>,
        #[arg(long, value_delimiter = ',', default_value = "1,2,3")]
        seeds: Vec<u64>,
        /// Largest number of minimiser iterations.
        #[arg(long, default_value_t = 12)]
        max_iters: u64,
        #[arg(long)]
        out: PathBuf,
        #[arg(long)]
        force: bool,
        #[arg(long, default_value = ".sandrubber-cache")]
        cache: PathBuf,
        #[arg(long)]
        no_cache: bool,
        #[arg(long, value_parser = clap::value_parser!(u16).range(1..=512))]
        threads: Option<u16>,
    },
    /// Benchmark: sphere-steps per second of our engine on 1 and 2 threads, side by side with
    /// LIGGGHTS and YADE on the same states, for the scenarios A (settled packing), B (clumps),
    /// C (fibres), D (mini direct shear), P (the paper specimen at a tenth of its volume); the
    /// kernel floor, stage breakdown and allocations.
    Bench {
        /// Scenarios to run, letters from A, B, C, D, P (P, the paper specimen at a tenth of its
        /// volume, is prepared once in ~6 min on 2 cores and cached; not in the default list).
        #[arg(long, value_delimiter = ',', default_value = "A,B,C,D")]
        scenario: Vec<String>,
        /// Number of spheres of scenario A.
        #[arg(long, default_value_t = 20_000)]
        spheres: usize,
        /// Timed steps (ours and LIGGGHTS).
        #[arg(long, default_value_t = 2_000)]
        steps: u64,
        /// Timed steps of YADE.
        #[arg(long, default_value_t = 300)]
        yade_steps: u64,
        /// Thread counts to time (LIGGGHTS: MPI processes).
        #[arg(long, value_delimiter = ',', default_value = "1,2")]
        threads: Vec<usize>,
        /// Time our engine only (do not run LIGGGHTS or YADE).
        #[arg(long)]
        ours_only: bool,
        /// Cache folder for the settled packing of scenario A and the consolidated specimens of D
        /// and P.
        #[arg(long, default_value = ".sandrubber-cache/bench")]
        cache: PathBuf,
        /// Settle the packing and prepare the specimens again instead of reading the cache.
        #[arg(long)]
        no_cache: bool,
        /// Repetitions, interleaved: each figure is the median over them, and the ratio to
        /// LIGGGHTS is also printed per repetition (measured side by side). On a shared machine
        /// speeds drift by tens of % within minutes; 3 or more gives a figure worth quoting.
        #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=20))]
        repeat: u16,
        /// Another sandrubber binary (e.g. built from the previous commit) timed right after ours
        /// in every repetition on the same scenarios; prints this build / baseline per
        /// repetition and the median, for the full step and the kernel floor.
        #[arg(long, value_name = "BIN")]
        baseline: Option<PathBuf>,
        /// Width of our near lists as a fraction of the skin (default 0.2; 1 visits every pair of
        /// the Verlet list, as without near lists). No result depends on it, only the speed; not
        /// passed to --baseline.
        #[arg(long, value_parser = parse_fraction)]
        near_fraction: Option<f64>,
        /// Our spherical bodies do not carry their orientation forward (LIGGGHTS' nve/sphere
        /// carries none; YADE, and ours by default, do). No force or motion depends on it, only
        /// the speed; not passed to --baseline.
        #[arg(long)]
        no_sphere_orientation: bool,
    },
}

/// A near-list width: a fraction of the skin in (0, 1].
fn parse_fraction(v: &str) -> Result<f64, String> {
    match v.trim().parse::<f64>() {
        Ok(f) if f > 0.0 && f <= 1.0 => Ok(f),
        _ => Err(format!(
            "expected a fraction of the skin greater than 0 and at most 1, got '{v}'"
        )),
    }
}
