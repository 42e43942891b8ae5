//! The direct-shear test at a reduced size: preparation (mass fraction, porosity report), the
//! servo, the trends of the paper (more rubber: lower peak, less dilation; spheres: less strength
//! than clumps, and — against the paper, see that test — less dilation), determinism, the run
//! folder, the sweep's collection, and bad run files.
//!
//! The specimens are the mini preset in a 10 × 5 mm box sheared to 8 % strain (a few hundred
//! grains): big enough for the signs of the effects the tests assert, which are large; their sizes
//! are printed, not asserted. The runs are shared between tests (run once, lazily).

use sandrubber::scenario::shear::{self, config};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

fn test_config(rubber: f64, variant: &str, seed: u64) -> config::ShearConfig {
    let text = format!(
        r#"
preset = "mini"
name = "test-{variant}-{rubber}"
[box]
diameter = "10 mm"
height = "5 mm"
[specimen]
rubber_fraction = {rubber}
variant = "{variant}"
[loading]
max_shear_strain = 0.08
[run]
seed = {seed}
record_every_strain = 0.004
vtk_frames = 1
"#
    );
    config::from_str(&text, "tests/shear.rs").unwrap_or_else(|e| panic!("{e}"))
}

struct Run {
    dir: PathBuf,
    summary: shear::report::Summary,
}

fn run(rubber: f64, variant: &str, seed: u64) -> Run {
    let cfg = test_config(rubber, variant, seed);
    let dir = std::env::temp_dir().join(format!(
        "sandrubber-shear-test-{}-{variant}-{rubber}-{seed}",
        std::process::id()
    ));
    sandrubber::io::output::prepare_dir(&dir, true).unwrap();
    let mut cb = |_: &str, _: f64| {};
    let (text, outcome) =
        shear::execute(&cfg, Path::new("."), &dir, &mut cb).unwrap_or_else(|e| panic!("{e}"));
    eprintln!("{text}");
    Run {
        dir,
        summary: shear::report::summary(&cfg, &outcome),
    }
}

/// Pure sand (clumps), 40 % rubber (clumps), pure sand (spheres): run side by side, each on a
/// thread of its own (results do not depend on the thread count).
fn runs() -> &'static [Run; 3] {
    static R: OnceLock<[Run; 3]> = OnceLock::new();
    R.get_or_init(|| {
        let specs = [(0.0, "clumps"), (0.4, "clumps"), (0.0, "spheres")];
        let jobs = sandrubber::parallel::jobs_for(specs.len(), None);
        let mut done = sandrubber::parallel::independent(specs.len(), jobs, |k| {
            run(specs[k].0, specs[k].1, 1)
        })
        .into_iter();
        std::array::from_fn(|_| done.next().unwrap())
    })
}

#[test]
fn preparation_meets_the_requested_mass_fraction_and_reports_porosity() {
    for r in runs() {
        let p = &r.summary.preparation;
        // Whole fibres: the rubber mass can miss the request by at most half a fibre per layer;
        // a fibre is ≈ 4.9e-6 kg of a specimen of ≈ 4e-4 kg, so 4 × 0.5 × 1.2 % ≈ 2.5 % absolute
        // is the granularity bound.
        assert!(
            (p.rubber_mass_fraction - p.rubber_mass_fraction_target).abs() < 0.025,
            "{}: mass fraction {} for {}",
            r.summary.name,
            p.rubber_mass_fraction,
            p.rubber_mass_fraction_target
        );
        assert!(p.porosity > 0.0 && p.porosity < 1.0, "{}", p.porosity);
        assert!(p.pebble_porosity.is_finite());
        assert_eq!(p.layers.len(), 4);
        if p.rubber_mass_fraction_target == 0.0 {
            assert_eq!(p.fibres, 0);
        } else {
            assert!(p.fibres > 0);
        }
        assert!(
            p.inertial_number < 2e-3,
            "inertial number {}",
            p.inertial_number
        );
    }
}

#[test]
fn servo_holds_the_normal_stress_within_two_percent() {
    for r in &runs()[..2] {
        // Means over each row interval (0.4 % strain here); the instantaneous force fluctuates
        // with the contact network, the requirement is on the held stress as the curve reads it.
        let s = &r.summary.servo;
        assert!(
            s.max_window_deviation < 0.02,
            "{}: window deviation {}",
            r.summary.name,
            s.max_window_deviation
        );
        assert!(s.mean_deviation.abs() < 0.01, "{}", s.mean_deviation);
    }
}

#[test]
fn more_rubber_lowers_the_peak_and_the_dilation() {
    let [sand, rubber, _] = runs();
    let (a, b) = (&sand.summary, &rubber.summary);
    eprintln!(
        "peak τ: sand {:.2} kPa, 40 % rubber {:.2} kPa; final εv: {:+.3} %, {:+.3} %; ψ {:.2}°, {:.2}°",
        a.peak_tau_pa / 1e3,
        b.peak_tau_pa / 1e3,
        100.0 * a.final_volumetric_strain,
        100.0 * b.final_volumetric_strain,
        a.dilation_angle_deg,
        b.dilation_angle_deg
    );
    assert!(b.peak_tau_pa < a.peak_tau_pa);
    assert!(b.final_volumetric_strain < a.final_volumetric_strain);
}

/// The paper (§4.4) finds that spheres underestimate strength and overestimate dilation. The
/// first is asserted (one seed: clumps 207 kPa against spheres 90 kPa, a factor far outside the
/// packing spread of ±15–30 % seen at these sizes). The second is not reproduced: the sphere
/// specimen dilates about half as much as the clump one. Seeds 1–3 (this test's box): clumps
/// +8.9, +9.2, +10.3 %, spheres +2.9, +3.7, +5.0 % — no overlap. Measured and ruled out as causes
/// (README, "Why clumps dilate more here"): the grain resolution (clumps at distance 140 dilate
/// +7.6 %, +7.7 % at the same true porosity) and the porosity convention (spheres counted by their
/// own volume: +4.3 to +4.8 %). At equal true porosity angular grains are the relatively denser
/// assembly (angularity raises both limiting porosities), so the measured direction, the one the
/// literature on grain shape finds, is asserted.
#[test]
fn spheres_give_less_strength_and_less_dilation_than_clumps() {
    let [clumps, _, spheres] = runs();
    let (a, b) = (&clumps.summary, &spheres.summary);
    eprintln!(
        "peak τ: clumps {:.2} kPa, spheres {:.2} kPa; final εv: {:+.3} %, {:+.3} %; ψ {:.2}°, {:.2}°",
        a.peak_tau_pa / 1e3,
        b.peak_tau_pa / 1e3,
        100.0 * a.final_volumetric_strain,
        100.0 * b.final_volumetric_strain,
        a.dilation_angle_deg,
        b.dilation_angle_deg
    );
    assert!(b.peak_tau_pa < a.peak_tau_pa);
    assert!(b.final_volumetric_strain < a.final_volumetric_strain);
}

#[test]
fn run_folder_has_every_output_and_the_sweep_collects_it() {
    let r = &runs()[1];
    for f in [
        "shear.csv",
        "summary.json",
        "summary.txt",
        "tau.png",
        "volumetric.png",
        "coordination.png",
        "strong_contacts.png",
        "anisotropy.png",
        "rose.png",
        "vertical_section.png",
        "fibre_bending.png",
        "fibre_forces.png",
        "series.pvd",
    ] {
        assert!(
            r.dir.join(f).is_file(),
            "{} missing in {}",
            f,
            r.dir.display()
        );
    }
    let header = std::fs::read_to_string(r.dir.join("shear.csv")).unwrap();
    assert!(header
        .lines()
        .next()
        .unwrap()
        .contains("volumetric_strain_dilation_positive"));
    // Collect two finished runs as a sweep.
    let sweep = std::env::temp_dir().join(format!("sandrubber-sweep-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&sweep);
    std::fs::create_dir_all(&sweep).unwrap();
    for (k, run) in runs()[..2].iter().enumerate() {
        let d = sweep.join(format!("run{k}"));
        std::fs::create_dir_all(&d).unwrap();
        for f in ["summary.json", "shear.csv"] {
            std::fs::copy(run.dir.join(f), d.join(f)).unwrap();
        }
    }
    let table = sandrubber::scenario::sweep::collect(&sweep).unwrap();
    assert!(table.contains("run0") && table.contains("run1"), "{table}");
    let csv = std::fs::read_to_string(sweep.join("summary.csv")).unwrap();
    assert_eq!(csv.lines().count(), 3);
    assert!(sweep.join("strong_contacts.png").is_file());
    assert!(sweep.join("tau_clumps_100kPa.png").is_file());
}

#[test]
fn sweep_job_file_has_one_command_per_run() {
    let pts = sandrubber::scenario::sweep::points(
        &[0.0, 0.1, 0.2],
        &[5e4, 1e5],
        &[config::Variant::Clumps, config::Variant::Spheres],
        &[1, 2],
    );
    let jobs = sandrubber::scenario::sweep::job_file(
        "sandrubber",
        "--preset mini",
        Path::new("out"),
        &pts,
    );
    assert_eq!(jobs.lines().count(), 24);
    let mut names: Vec<&str> = jobs
        .lines()
        .map(|l| l.rsplit(' ').next().unwrap())
        .collect();
    names.sort();
    names.dedup();
    assert_eq!(names.len(), 24, "run folders must differ");
}

#[test]
fn bad_run_files_are_refused_with_file_and_field() {
    let exe = env!("CARGO_BIN_EXE_sandrubber");
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/bad_shear");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(files.len() >= 12);
    for f in files {
        let out_dir =
            std::env::temp_dir().join(format!("sandrubber-bad-shear-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&out_dir);
        let o = Command::new(exe)
            .args([
                "shear",
                f.to_str().unwrap(),
                "--out",
                out_dir.to_str().unwrap(),
            ])
            .output()
            .unwrap();
        let err = String::from_utf8_lossy(&o.stderr);
        let name = f.file_name().unwrap().to_string_lossy().to_string();
        assert_eq!(o.status.code(), Some(2), "{name}: {err}");
        assert!(
            err.contains(&name),
            "{name}: message does not name the file: {err}"
        );
        assert!(!err.contains("panicked"), "{name}: {err}");
        assert_eq!(
            err.lines().count(),
            1,
            "{name}: one message expected: {err}"
        );
        assert!(!out_dir.exists(), "{name}: an output folder was left");
    }
}

/// Also for other Verlet skins (a numerical setting): the compaction's and the shear's wider
/// than the defaults give the same rows, bit for bit; and under `run.dt_rule = "contacts"` and
/// `"adaptive"` (other rows, as their steps are longer) on 1 and 2 threads alike.
#[test]
fn same_seed_gives_bit_identical_shear_rows_on_one_and_two_threads_and_any_skin() {
    // A small box (6 × 3 mm, ~40 grains) keeps this quick; determinism does not need a big one.
    let mut cfg = test_config(0.2, "clumps", 3);
    cfg.box_.diameter = sandrubber::units::Length(6e-3);
    cfg.box_.height = sandrubber::units::Length(3e-3);
    cfg.loading.max_shear_strain = 0.004;
    cfg.run.record_every_strain = 0.001;
    let rows_with = |threads: usize, cfg: &config::ShearConfig, any_processor: bool| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        let dir = std::env::temp_dir().join(format!(
            "sandrubber-shear-threads-{}-{threads}",
            std::process::id()
        ));
        sandrubber::io::output::prepare_dir(&dir, true).unwrap();
        let mut cb = |_: &str, _: f64| {};
        // The run steps its world on the thread that calls it: there the hot loops' copies
        // for any processor are chosen instead of the AVX ones (`engine::wide::baseline`).
        let (_, o) = pool
            .install(|| {
                let mut run = || shear::execute(cfg, Path::new("."), &dir, &mut cb);
                if any_processor {
                    sandrubber::engine::wide::baseline(run)
                } else {
                    run()
                }
            })
            .unwrap_or_else(|e| panic!("{e}"));
        o.rows
            .iter()
            .map(|r| r.values().map(f64::to_bits))
            .collect::<Vec<_>>()
    };
    let rows = |threads: usize, cfg: &config::ShearConfig| rows_with(threads, cfg, false);
    let (a, b) = (rows(1, &cfg), rows(2, &cfg));
    assert!(!a.is_empty());
    // The hot loops compiled for any processor give the AVX copies' rows, with the paper's
    // plain law and with rolling resistance on the sand (the general kernel): clumps, fibres,
    // cylinder walls and the servo. (On a processor without AVX both take the same copies.)
    assert_eq!(
        a,
        rows_with(2, &cfg, true),
        "the AVX copies change the rows"
    );
    let mut rolling = cfg.clone();
    rolling.specimen.rolling_resistance = Some(0.05);
    let r = rows(1, &rolling);
    assert_ne!(a, r, "rolling resistance must change the rows");
    assert_eq!(
        r,
        rows_with(1, &rolling, true),
        "the AVX copies change the rows with rolling resistance"
    );
    assert_eq!(a, b, "1 and 2 threads differ");
    let mut skins = cfg.clone();
    skins.run.compaction_skin = 0.5;
    skins.run.skin = 0.6;
    assert_eq!(a, rows(2, &skins), "other skins change the rows");
    // The contacts' time step is summed in list order, which no thread count changes.
    let mut contacts = cfg.clone();
    contacts.run.dt_rule = config::DtRule::Contacts;
    let c1 = rows(1, &contacts);
    assert_ne!(a, c1, "the contacts rule must change the step");
    assert_eq!(
        c1,
        rows(2, &contacts),
        "1 and 2 threads differ under the contacts rule"
    );
    // The adaptive rule's steps are set at the builds of the near lists, which the
    // displacements decide, not the threads (it depends on the skins instead: README,
    // Time-step rule).
    let mut adaptive = cfg.clone();
    adaptive.run.dt_rule = config::DtRule::Adaptive;
    let d1 = rows(1, &adaptive);
    assert_ne!(
        c1, d1,
        "the adaptive rule must change the compaction's step"
    );
    assert_eq!(
        d1,
        rows(2, &adaptive),
        "1 and 2 threads differ under the adaptive rule"
    );
}

/// A small box (6 × 3 mm, ~40 grains, 20 % rubber, seed 3) sheared to 0.2 %: quick, for settings
/// whose effect shows at once.
fn small_box() -> config::ShearConfig {
    let mut cfg = test_config(0.2, "clumps", 3);
    cfg.box_.diameter = sandrubber::units::Length(6e-3);
    cfg.box_.height = sandrubber::units::Length(3e-3);
    cfg.loading.max_shear_strain = 0.002;
    cfg.run.record_every_strain = 0.001;
    cfg
}

/// Runs `cfg` in a temporary folder (removed after) and returns the summary text and summary.
fn run_in_temp(cfg: &config::ShearConfig, tag: &str) -> (String, shear::report::Summary) {
    let dir = std::env::temp_dir().join(format!("sandrubber-shear-{tag}-{}", std::process::id()));
    sandrubber::io::output::prepare_dir(&dir, true).unwrap();
    let mut cb = |_: &str, _: f64| {};
    let (text, outcome) =
        shear::execute(cfg, Path::new("."), &dir, &mut cb).unwrap_or_else(|e| panic!("{e}"));
    let _ = std::fs::remove_dir_all(&dir);
    (text, shear::report::summary(cfg, &outcome))
}

#[test]
fn mass_scaling_lengthens_the_step_by_its_square_root_and_says_so() {
    // Densities × 4: the critical step (√(m/k)) and the time step × 2, the inertial number
    // (∝ √ρ/h0) × 2·h0(1)/h0(4) — the heavier grains consolidate to another height —, the mass
    // fraction unchanged (every density scales alike, the same grains are placed); the summary
    // names it.
    let small = |f: f64| {
        let mut cfg = small_box();
        cfg.run.mass_scaling = f;
        let (text, summary) = run_in_temp(&cfg, &format!("mass-{f}"));
        (text, summary.preparation)
    };
    let (t1, a) = small(1.0);
    let (t4, b) = small(4.0);
    // Same specimen recipe and seed; only float order differs in the step-size arithmetic.
    assert!((b.dt_critical_s / a.dt_critical_s - 2.0).abs() < 1e-12);
    assert!((b.dt_s / a.dt_s - 2.0).abs() < 1e-12);
    let expected = 2.0 * a.height_m / b.height_m;
    assert!((b.inertial_number / a.inertial_number - expected).abs() < 1e-12);
    assert!((b.rubber_mass_fraction - a.rubber_mass_fraction).abs() < 1e-12);
    assert!(!t1.contains("MASS SCALING"));
    assert!(t4.contains("MASS SCALING ×4"), "{t4}");
    eprintln!(
        "dt {:.3e} → {:.3e} s; mass fraction {:.4} → {:.4}",
        a.dt_s, b.dt_s, a.rubber_mass_fraction, b.rubber_mass_fraction
    );
}

/// `run.dt_rule = "contacts"`: the preparation is the bound's, step for step; from consolidation
/// on the step is `dt_safety` × the contacts' critical step, longer than the bound's; the shear
/// checks it against the contacts of the moment and the summary says so.
#[test]
fn the_contacts_rule_lengthens_the_step_from_consolidation_on_and_checks_it() {
    let small = |rule: config::DtRule| {
        let mut cfg = small_box();
        cfg.run.dt_rule = rule;
        let (text, summary) = run_in_temp(&cfg, &format!("dt-rule-{rule:?}"));
        (text, summary, cfg.run.dt_safety)
    };
    let (t_bound, a, _) = small(config::DtRule::Bound);
    let (t_contacts, b, safety) = small(config::DtRule::Contacts);
    let layers = |s: &shear::report::Summary| {
        s.preparation
            .layers
            .iter()
            .map(|l| (l.steps, l.reached_height_m.to_bits()))
            .collect::<Vec<_>>()
    };
    assert_eq!(layers(&a), layers(&b), "the preparation must not change");
    let (pa, pb) = (&a.preparation, &b.preparation);
    assert!(pb.dt_critical_s > pa.dt_critical_s, "{pb:?}");
    // dt = safety × critical, one rounding apart.
    assert!((pb.dt_s / pb.dt_critical_s / safety - 1.0).abs() < 1e-12);
    assert!(pb
        .dt_set_by
        .contains("the contacts at the start of consolidation"));
    // Checked at the shear's first and last steps at least; the contacts of a specimen at rest
    // under σn do not stiffen by 1/safety² within 0.2 % strain.
    let r = b.dt_check.expect("checked under the contacts rule");
    assert!(r > 0.0 && r < 1.0, "dt / critical of the contacts {r}");
    assert_eq!(a.dt_check, None);
    assert!(
        t_contacts.contains("time step rule \"contacts\""),
        "{t_contacts}"
    );
    assert!(!t_bound.contains("time step rule"));
    eprintln!(
        "dt {:.3e} → {:.3e} s ({:.2} ×); largest dt / critical of the contacts in the shear {r:.3}",
        pa.dt_s,
        pb.dt_s,
        pb.dt_s / pa.dt_s
    );
}

/// `run.dt_rule = "adaptive"`: each layer's compaction takes steps of at least the bound's (and
/// longer ones where the near pairs allow); from consolidation on it is the contacts' rule; the
/// summary reports each layer's steps.
#[test]
fn the_adaptive_rule_lengthens_the_compactions_steps_never_below_the_bound() {
    let run = |rule: config::DtRule| {
        let mut cfg = small_box();
        cfg.run.dt_rule = rule;
        run_in_temp(&cfg, &format!("dt-adaptive-{rule:?}"))
    };
    let (_, a) = run(config::DtRule::Bound);
    let (text, b) = run(config::DtRule::Adaptive);
    let bound = a.preparation.dt_s;
    for (la, lb) in a.preparation.layers.iter().zip(&b.preparation.layers) {
        assert_eq!(la.adaptive_steps, None);
        let s = lb.adaptive_steps.expect("each layer reports its steps");
        // The bound's step is dt_safety × the bound's critical step in both runs: the same two
        // numbers multiplied, so equal to the last bit when it is taken; the mean is the layer's
        // summed steps over their number, each ≥ the bound's, the sum rounded once per step
        // (≤ 1.1e-16 relative each, ≤ 1e-10 over the < 1e6 steps of a layer).
        assert!(s.dt_min >= bound, "{s:?} against the bound's {bound:e}");
        assert!(s.dt_max >= s.dt_min);
        assert!(s.dt_mean >= bound * (1.0 - 1e-9), "{s:?}");
        assert!(s.dt_mean <= s.dt_max * (1.0 + 1e-9), "{s:?}");
    }
    // The first layer falls loose onto the floor, its grains near few others: its steps must be
    // longer than the bound's on the whole. (How many steps a layer takes is not compared: the
    // two runs' packings part at once, and whether a layer jams, which decides its steps, is a
    // matter of the packing.)
    let first = b.preparation.layers[0].adaptive_steps.unwrap();
    assert!(first.dt_mean > 1.2 * bound, "{first:?} against {bound:e}");
    assert!(b
        .preparation
        .dt_set_by
        .contains("the contacts at the start of consolidation"));
    let r = b.dt_check.expect("checked as under the contacts rule");
    assert!(r > 0.0 && r < 1.0, "dt / critical of the contacts {r}");
    assert!(text.contains("time step rule \"adaptive\""), "{text}");
    assert!(text.contains("list builds"), "{text}");
    eprintln!(
        "layer 1 dt {:.3e}–{:.3e} s, mean {:.3e} s, against the bound's {bound:.3e} s",
        first.dt_min, first.dt_max, first.dt_mean
    );
}

/// A specimen whose porosity target leaves too little solid is flagged, not passed off as the
/// requested one: with bubble-packing distance 140 (~30 overlapping spheres per grain) the pebble
/// count of 0.19 inserts a third of the grains needed, and the specimen settles to about half the
/// height it was compacted to (measured in a 14 × 7 mm box: 48 %, true porosity 0.77 after
/// compaction). The 10 × 5 mm clump run at distance 100 is not flagged.
#[test]
fn a_too_loose_specimen_is_flagged() {
    let text = r#"
preset = "mini"
name = "test-too-loose"
[box]
diameter = "7 mm"
height = "3.5 mm"
[specimen]
rubber_fraction = 0.0
layers = 2
grain_size_min = "0.9 mm"
grain_size_max = "1.5 mm"
[shapes]
procedural = 4
distance = 140
[loading]
max_shear_strain = 0.005
[run]
record_every_strain = 0.0025
vtk_frames = 1
"#;
    let cfg = config::from_str(text, "tests/shear.rs").unwrap_or_else(|e| panic!("{e}"));
    let dir = std::env::temp_dir().join(format!("sandrubber-shear-loose-{}", std::process::id()));
    sandrubber::io::output::prepare_dir(&dir, true).unwrap();
    let (report, outcome) = shear::execute(&cfg, Path::new("."), &dir, &mut |_: &str, _: f64| {})
        .unwrap_or_else(|e| panic!("{e}"));
    let s = shear::report::summary(&cfg, &outcome);
    eprintln!(
        "h0 {:.3} mm, {:.2} of the compacted height; true porosity after compaction {:.3}",
        s.preparation.height_m * 1e3,
        s.preparation.settlement().unwrap(),
        s.preparation.porosity_after_compaction
    );
    assert!(s.preparation.too_loose(), "{report}");
    assert!(report.contains("THE SPECIMEN IS TOO LOOSE"), "{report}");
    // The healthy runs of this file are not flagged.
    for r in &runs()[..2] {
        assert!(!r.summary.preparation.too_loose(), "{}", r.summary.name);
        assert!(!shear::report::summary_text(&r.summary).contains("TOO LOOSE"));
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// The estimate times the first layer as the run places it: a loose cloud at rest under the
/// plate raised above it. Falling from rest for 320 steps of ~1.4e-7 s, a grain moves
/// g·t²/2 ≈ 1e-8 m, a thousandth of the compaction's half skin (~9e-6 m): no list rebuild
/// can be due, and the step counts follow from the configuration alone. (The estimate once boxed the cloud under a
/// plate at the layer's final height; the cloud exploded, rebuilt its lists every step and the
/// speed came out ~10× too low.)
#[test]
fn the_estimate_times_a_layer_at_rest_and_counts_the_steps() {
    let cfg = test_config(0.2, "clumps", 3);
    let base = Path::new(".");
    let shapes = shear::grain_shapes(&cfg, base).unwrap_or_else(|e| panic!("{e}"));
    let materials =
        sandrubber::io::config::materials(&cfg.materials, base).unwrap_or_else(|e| panic!("{e}"));
    let e = sandrubber::parallel::on_worker(|| shear::estimate(&cfg, &shapes, &materials))
        .unwrap_or_else(|e| panic!("{e}"));
    eprintln!(
        "estimate: {} spheres, dt {:.3e} s, {:.3e} sphere-steps/s, {} rebuilds in {} steps",
        e.spheres,
        e.dt,
        e.sphere_steps_per_second,
        e.timed_rebuilds,
        shear::ESTIMATE_STEPS
    );
    assert_eq!(e.timed_rebuilds, 0, "the layer is not at rest");
    let d = cfg.box_.diameter.0;
    let shear_steps = cfg.loading.max_shear_strain * d / cfg.loading.shear_velocity.0 / e.dt;
    // Truncated to whole steps.
    assert_eq!(e.shear_steps, shear_steps as u64);
    assert!(e.sphere_steps_per_second > 0.0 && e.hours.is_finite());
}
