//! The outputs of a direct-shear run: `shear.csv`, `summary.json`/`summary.txt`, the plots, and
//! the preparation report. VTK frames are written while running (see [`super::run`]).

use super::config::ShearConfig;
use super::measure::{Row, HEADER};
use super::specimen::LayerReport;
use super::Outcome;
use crate::io::atomic::write_atomic;
use crate::io::plot::{self, LinePlot, Series};
use crate::io::plot_more;
use std::fmt::Write as _;
use std::path::Path;

/// What the preparation reached.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Preparation {
    pub layers: Vec<LayerReport>,
    pub grains: usize,
    pub fibres: usize,
    pub spheres: usize,
    pub solid_volume_m3: f64,
    pub rubber_mass_fraction_target: f64,
    pub rubber_mass_fraction: f64,
    pub porosity_target: f64,
    pub porosity_counts: super::config::PorosityCounts,
    /// Porosities with the true (union) solid volume.
    pub porosity_after_compaction: f64,
    /// Porosities with PFC's count for clumps (summed member-sphere volumes).
    pub pebble_porosity_after_compaction: f64,
    pub pebble_porosity: f64,
    pub height_after_compaction_m: f64,
    /// After consolidation under σn (the start of shearing).
    pub porosity: f64,
    pub height_m: f64,
    pub consolidation_steps: u64,
    pub dt_s: f64,
    pub dt_critical_s: f64,
    pub dt_set_by: String,
    /// `run.mass_scaling` (1: real masses; the inertial number is that of the scaled densities).
    #[serde(default = "one")]
    pub mass_scaling: f64,
    pub inertial_number: f64,
    pub fibre_sphere_density: f64,
    /// Fibre bonds, and those intact at the start of the shear (bond breakage may break some
    /// during the preparation).
    #[serde(default)]
    pub bonds: usize,
    #[serde(default)]
    pub bonds_intact: usize,
}

/// Height under σn over the compacted height below which a specimen is too loose. Healthy
/// specimens settle by a few % at most (10 × 5 mm box: 0.96–1.04); one prepared with too little
/// solid collapses (distance 140 with the pebble count: 0.48).
pub const LOOSE_SETTLEMENT: f64 = 0.8;

impl Preparation {
    /// Height under σn over the height of the last compacted layer's target (`None` without
    /// layers).
    pub fn settlement(&self) -> Option<f64> {
        self.layers
            .last()
            .map(|l| self.height_m / l.target_height_m)
    }

    /// Whether the specimen settled below [`LOOSE_SETTLEMENT`] of its compacted height: the
    /// solid inserted for the porosity target was too little.
    pub fn too_loose(&self) -> bool {
        self.settlement().is_some_and(|r| r < LOOSE_SETTLEMENT)
    }
}

/// The summary written as `summary.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Summary {
    pub name: String,
    pub variant: String,
    pub rubber_fraction: f64,
    pub normal_stress_pa: f64,
    pub seed: u64,
    pub peak_tau_pa: f64,
    pub strain_at_peak: f64,
    pub residual_tau_pa: f64,
    pub peak_friction_angle_deg: f64,
    pub residual_friction_angle_deg: f64,
    pub dilation_angle_deg: f64,
    pub max_dilation_rate: f64,
    pub final_volumetric_strain: f64,
    pub strong_share_final: [f64; 3],
    pub anisotropy_final: f64,
    pub coordination_start: f64,
    pub coordination_end: f64,
    pub fibre_bending_angle_start_deg: f64,
    pub fibre_bending_angle_end_deg: f64,
    pub servo: super::measure::ServoStats,
    /// The effects and model parameters switched on (name, SI value).
    pub effects: Vec<(String, f64)>,
    /// Fibre bonds intact at the end of the shear.
    pub bonds_intact_end: usize,
    pub preparation: Preparation,
    pub wall_seconds: f64,
    pub shear_sphere_steps_per_second: f64,
    /// `run.dt_rule` (absent when it is the default, `"bound"`).
    #[serde(skip_serializing_if = "super::config::DtRule::is_bound")]
    pub dt_rule: super::config::DtRule,
    /// `run.dt_rule = "contacts"` or `"adaptive"`: the largest time step / critical step of the
    /// contacts of the moment over the shear's checks (absent under the default rule).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub dt_check: Option<f64>,
}

fn err(path: &Path, e: impl std::fmt::Display) -> String {
    format!("{}: {e}", path.display())
}

fn col(rows: &[Row], f: impl Fn(&Row) -> f64) -> Vec<f64> {
    rows.iter().map(f).collect()
}

pub fn summary(cfg: &ShearConfig, o: &Outcome) -> Summary {
    let f = &o.features;
    let sn = cfg.loading.normal_stress.0;
    let last = o.rows.last();
    let first = o.rows.first();
    Summary {
        name: cfg.name.clone(),
        variant: cfg.specimen.variant.key().into(),
        rubber_fraction: cfg.specimen.rubber_fraction,
        normal_stress_pa: sn,
        seed: cfg.run.seed,
        peak_tau_pa: f.peak_tau,
        strain_at_peak: f.strain_at_peak,
        residual_tau_pa: f.residual_tau,
        peak_friction_angle_deg: (f.peak_tau / sn).atan().to_degrees(),
        residual_friction_angle_deg: (f.residual_tau / sn).atan().to_degrees(),
        dilation_angle_deg: f.dilation_angle_deg,
        max_dilation_rate: f.max_dilation_rate,
        final_volumetric_strain: f.final_volumetric_strain,
        strong_share_final: last
            .map(|r| [r.strong_ss, r.strong_sr, r.strong_rr])
            .unwrap_or([f64::NAN; 3]),
        anisotropy_final: last.map(|r| r.anisotropy).unwrap_or(f64::NAN),
        coordination_start: first.map(|r| r.coordination).unwrap_or(f64::NAN),
        coordination_end: last.map(|r| r.coordination).unwrap_or(f64::NAN),
        fibre_bending_angle_start_deg: first.map(|r| r.fibre_bending_angle_deg).unwrap_or(f64::NAN),
        fibre_bending_angle_end_deg: last.map(|r| r.fibre_bending_angle_deg).unwrap_or(f64::NAN),
        servo: o.servo,
        effects: cfg
            .active
            .iter()
            .map(|a| (a.effect.name.to_string(), a.value))
            .collect(),
        bonds_intact_end: o.bonds_intact_end,
        preparation: o.prep.clone(),
        wall_seconds: o.wall_seconds,
        shear_sphere_steps_per_second: o.sphere_steps_per_second,
        dt_rule: cfg.run.dt_rule,
        dt_check: o.dt_check,
    }
}

fn one() -> f64 {
    1.0
}

/// The human-readable summary.
pub fn summary_text(s: &Summary) -> String {
    let p = &s.preparation;
    let mut t = String::new();
    let _ = writeln!(
        t,
        "{}: {} variant, rubber {:.0} % by mass, σn = {:.0} kPa, seed {}",
        s.name,
        s.variant,
        100.0 * s.rubber_fraction,
        s.normal_stress_pa / 1e3,
        s.seed
    );
    if !s.effects.is_empty() {
        let _ = writeln!(
            t,
            "effects and parameters: {}",
            s.effects
                .iter()
                .map(|(n, v)| format!("{n} = {v:.4e}"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let _ = writeln!(
        t,
        "specimen: {} grains, {} fibres, {} spheres; rubber mass fraction {:.4} (asked {:.4})",
        p.grains, p.fibres, p.spheres, p.rubber_mass_fraction, p.rubber_mass_fraction_target
    );
    for l in &p.layers {
        let _ = writeln!(
            t,
            "  layer {}: {} grains, {} fibres, plate at {:.3} mm (target {:.3} mm){}{}",
            l.layer,
            l.grains,
            l.fibres,
            l.reached_height_m * 1e3,
            l.target_height_m * 1e3,
            if l.jammed {
                ", stopped at the stress cap"
            } else {
                ""
            },
            l.adaptive_steps
                .map_or(String::new(), |a| format!("; {} steps, {a}", l.steps))
        );
    }
    let _ = writeln!(
        t,
        "porosity (true solid volume) {:.4} after compaction (h = {:.3} mm), {:.4} under σn (h0 = {:.3} mm)",
        p.porosity_after_compaction,
        p.height_after_compaction_m * 1e3,
        p.porosity,
        p.height_m * 1e3,
    );
    let _ = writeln!(
        t,
        "porosity (PFC count, member-sphere volumes summed) {:.4} after compaction, {:.4} under σn; target {:.2} counted as {:?}",
        p.pebble_porosity_after_compaction, p.pebble_porosity, p.porosity_target, p.porosity_counts
    );
    // With the pebble count and many overlapping spheres per grain (bubble-packing distance
    // 140: ~30) the summed member volumes are ~3× the grain volume, so a PFC-counted 0.19
    // leaves a true porosity near 0.77 and the specimen collapses under σn.
    if p.too_loose() {
        let top = p.layers.last().map_or(f64::NAN, |l| l.target_height_m);
        let _ = writeln!(
            t,
            "WARNING: THE SPECIMEN IS TOO LOOSE — under σn it settled to {:.0} % of the {:.3} mm it was compacted to (true porosity {:.2} after compaction): the porosity target counted as {:?} left too little solid for this grain resolution; count it as solid (specimen.porosity_counts = \"solid\") or lower the target",
            100.0 * p.settlement().unwrap_or(f64::NAN),
            top * 1e3,
            p.porosity_after_compaction,
            p.porosity_counts
        );
    }
    let _ = writeln!(
        t,
        "time step {:.3e} s = {:.2} × critical {:.3e} s (set by {}); inertial number {:.2e}",
        p.dt_s,
        p.dt_s / p.dt_critical_s,
        p.dt_critical_s,
        p.dt_set_by,
        p.inertial_number
    );
    if let Some(r) = s.dt_check {
        // The leapfrog is stable up to √2 × the per-body critical step (module text of
        // engine::timestep): above 1 the margin the safety factor left is used up.
        let _ = writeln!(
            t,
            "{}time step rule \"{}\": the step was at most {r:.2} × the critical step of the contacts of the moment during the shear (checked every {} steps; stable up to {:.2} ×){}",
            if r > 1.0 { "WARNING: " } else { "" },
            s.dt_rule.key(),
            super::config::DT_CHECK_STEPS,
            std::f64::consts::SQRT_2,
            if r > 1.0 {
                "; the contacts stiffened past the safety margin: lower run.dt_safety or use run.dt_rule = \"bound\""
            } else {
                ""
            }
        );
    }
    if p.mass_scaling != 1.0 {
        let _ = writeln!(
            t,
            "MASS SCALING ×{}: densities ×{0}, gravity ÷{0} (weights unchanged); time step and inertial number ×{:.3} against real masses",
            p.mass_scaling,
            p.mass_scaling.sqrt()
        );
    }
    let _ = writeln!(
        t,
        "peak τ = {:.2} kPa at γ = {:.2} % (φ_peak = {:.2}°); residual τ = {:.2} kPa (φ_res = {:.2}°)",
        s.peak_tau_pa / 1e3,
        100.0 * s.strain_at_peak,
        s.peak_friction_angle_deg,
        s.residual_tau_pa / 1e3,
        s.residual_friction_angle_deg
    );
    let _ = writeln!(
        t,
        "dilation angle ψ = {:.2}°; final volumetric strain {:+.3} % (dilation positive)",
        s.dilation_angle_deg,
        100.0 * s.final_volumetric_strain
    );
    let _ = writeln!(
        t,
        "strong contacts at the end: S–S {:.3}, S–R {:.3}, R–R {:.3}; fabric anisotropy {:.3}",
        s.strong_share_final[0],
        s.strong_share_final[1],
        s.strong_share_final[2],
        s.anisotropy_final
    );
    // A specimen without fibres has no bending angle (the mean over none is NaN in the data).
    let bending =
        if s.fibre_bending_angle_start_deg.is_nan() && s.fibre_bending_angle_end_deg.is_nan() {
            "no fibres".to_string()
        } else {
            format!(
                "fibre mean bending angle {:.2}° → {:.2}°",
                s.fibre_bending_angle_start_deg, s.fibre_bending_angle_end_deg
            )
        };
    let _ = writeln!(
        t,
        "coordination {:.3} → {:.3}; {bending}",
        s.coordination_start, s.coordination_end
    );
    if p.bonds > 0 && (p.bonds_intact < p.bonds || s.bonds_intact_end < p.bonds) {
        let _ = writeln!(
            t,
            "fibre bonds broken: {} of {} during the preparation, {} more during the shear",
            p.bonds - p.bonds_intact,
            p.bonds,
            p.bonds_intact.saturating_sub(s.bonds_intact_end)
        );
    }
    let _ = writeln!(
        t,
        "servo: σn held to {:.2} % (largest deviation of the means over each row interval), instantaneous RMS {:.2} %",
        100.0 * s.servo.max_window_deviation,
        100.0 * s.servo.rms_deviation
    );
    if !s.servo.usable() {
        let _ = writeln!(
            t,
            "WARNING: NOT A USABLE RUN — the servo did not hold σn (usable runs stay within {:.0} %): the specimen did not carry its normal stress, so τ and the dilation above are not results of the model",
            100.0 * super::measure::SERVO_USABLE
        );
    }
    let _ = writeln!(
        t,
        "wall time {:.1} s; shear stage {:.3e} sphere-steps/s",
        s.wall_seconds, s.shear_sphere_steps_per_second
    );
    t
}

/// `shear.csv`.
pub fn csv_text(rows: &[Row]) -> String {
    let mut t = HEADER.join(",");
    t.push('\n');
    for r in rows {
        let v = r.values();
        let line: Vec<String> = v.iter().map(|x| format!("{x:e}")).collect();
        t.push_str(&line.join(","));
        t.push('\n');
    }
    t
}

fn line(path: &Path, title: &str, x: &str, y: &str, series: &[Series]) -> Result<(), String> {
    plot::write_line_plot(
        path,
        &LinePlot {
            title,
            x_label: x,
            y_label: y,
            series,
        },
    )
    .map_err(|e| e.to_string())
}

/// Writes everything but the VTK frames; returns the summary text.
pub fn write(dir: &Path, cfg: &ShearConfig, o: &Outcome) -> Result<String, String> {
    let s = summary(cfg, o);
    let text = summary_text(&s);
    let p = dir.join("shear.csv");
    write_atomic(&p, csv_text(&o.rows).as_bytes()).map_err(|e| err(&p, e))?;
    let p = dir.join("summary.json");
    let j = serde_json::to_string_pretty(&s).map_err(|e| err(&p, e))?;
    write_atomic(&p, j.as_bytes()).map_err(|e| err(&p, e))?;
    let p = dir.join("summary.txt");
    write_atomic(&p, text.as_bytes()).map_err(|e| err(&p, e))?;
    let rows = &o.rows;
    let g = col(rows, |r| 100.0 * r.shear_strain);
    let ser = |label: &str, y: Vec<f64>| Series {
        label: label.into(),
        x: g.clone(),
        y,
    };
    let title = format!(
        "{} — {:.0} % rubber, σn = {:.0} kPa, {}",
        cfg.name,
        100.0 * cfg.specimen.rubber_fraction,
        cfg.loading.normal_stress.0 / 1e3,
        cfg.specimen.variant.key()
    );
    let gx = "shear strain u/D [%]";
    line(
        &dir.join("tau.png"),
        &title,
        gx,
        "shear stress τ [kPa]",
        &[
            ser("τ (upper ring, nominal area)", col(rows, |r| r.tau / 1e3)),
            ser("τ (lower half)", col(rows, |r| r.tau_lower / 1e3)),
            ser("normal stress σn", col(rows, |r| r.sigma_n / 1e3)),
        ],
    )?;
    line(
        &dir.join("volumetric.png"),
        &title,
        gx,
        "volumetric strain [%] (dilation positive)",
        &[ser(
            "εv = Δh/h0",
            col(rows, |r| 100.0 * r.volumetric_strain),
        )],
    )?;
    line(
        &dir.join("coordination.png"),
        &title,
        gx,
        "coordination number (particles)",
        &[ser("Z = 2 Nc / Np", col(rows, |r| r.coordination))],
    )?;
    line(
        &dir.join("strong_contacts.png"),
        &title,
        gx,
        "share of strong contacts",
        &[
            ser("S–S", col(rows, |r| r.strong_ss)),
            ser("S–R", col(rows, |r| r.strong_sr)),
            ser("R–R", col(rows, |r| r.strong_rr)),
        ],
    )?;
    line(
        &dir.join("anisotropy.png"),
        &title,
        gx,
        "fabric anisotropy a",
        &[ser("a = √(3/2 d:d)", col(rows, |r| r.anisotropy))],
    )?;
    if o.prep.fibres > 0 {
        line(
            &dir.join("fibre_bending.png"),
            &title,
            gx,
            "mean bending angle ᾱ [°]",
            &[ser("ᾱ", col(rows, |r| r.fibre_bending_angle_deg))],
        )?;
        line(
            &dir.join("fibre_forces.png"),
            &title,
            gx,
            "fibre descriptors",
            &[
                ser("A_T", col(rows, |r| r.fibre_a_t)),
                ser("R_TC", col(rows, |r| r.fibre_r_tc)),
                ser("l/l0", col(rows, |r| r.fibre_length_ratio)),
            ],
        )?;
    }
    plot_more::write_rose(
        &dir.join("rose.png"),
        &format!("contact normals in the x–z plane — {}", cfg.name),
        &[
            ("start of shear".to_string(), o.rose_start.clone()),
            ("end of shear".to_string(), o.rose_end.clone()),
        ],
    )
    .map_err(|e| e.to_string())?;
    // Vertical section: the spheres within half a mean grain of the y = 0 plane, coloured by
    // their body's vertical displacement during shearing.
    let w = &o.specimen.world;
    let sp = &w.state.spheres;
    let bd = &w.state.bodies;
    let half = 0.25 * (cfg.specimen.grain_size_min.0 + cfg.specimen.grain_size_max.0);
    let pts: Vec<(f64, f64, f64, f64)> = (0..sp.len())
        .filter(|&k| sp.pos[k].y.abs() < half)
        .map(|k| {
            let b = sp.body[k] as usize;
            (
                sp.pos[k].x * 1e3,
                sp.pos[k].z * 1e3,
                (bd.pos[b].z - bd.pos0[b].z) * 1e3,
                sp.radius[k] * 1e3,
            )
        })
        .collect();
    plot_more::write_scatter(
        &dir.join("vertical_section.png"),
        "vertical displacement, section |y| < d̄/2",
        "x [mm]",
        "z [mm]",
        &pts,
        "Δz [mm]",
    )
    .map_err(|e| e.to_string())?;
    Ok(text)
}
