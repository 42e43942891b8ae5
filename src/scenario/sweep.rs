//! Sweeps of direct-shear runs over rubber fraction × normal stress × shape variant (× seed).
//!
//! Every run is independent and goes to its own folder `<out>/<run name>/` (the same files as
//! `sandrubber shear`). A sweep can run them here one after another, or write a job file — one
//! `sandrubber shear …` command per line, for GNU parallel (`parallel < jobs.txt`) or a Slurm array
//! (`sed -n "${SLURM_ARRAY_TASK_ID}p" jobs.txt | sh`) — and gather the finished runs afterwards
//! with `--collect`: `summary.csv` (one line per run) and the paper's comparison plots.

use super::shear::config::{ShearConfig, Variant};
use super::shear::measure::HEADER;
use crate::io::atomic::write_atomic;
use crate::io::plot::{self, LinePlot, Series};
use crate::io::plot_more;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// One run of the sweep.
#[derive(Debug, Clone)]
pub struct Point {
    pub rubber: f64,
    pub stress: f64,
    pub variant: Variant,
    pub seed: u64,
}

impl Point {
    /// Folder name, e.g. `r10_s100kPa_clumps_seed1`.
    pub fn name(&self) -> String {
        format!(
            "r{:02.0}_s{:.0}kPa_{}_seed{}",
            100.0 * self.rubber,
            self.stress / 1e3,
            self.variant.key(),
            self.seed
        )
    }

    /// The run's configuration: `base` with this point's values.
    pub fn config(&self, base: &ShearConfig) -> ShearConfig {
        let mut c = base.clone();
        c.specimen.rubber_fraction = self.rubber;
        c.loading.normal_stress = crate::units::Pressure(self.stress);
        c.specimen.variant = self.variant;
        c.run.seed = self.seed;
        c.name = format!("{}-{}", base.name, self.name());
        c
    }
}

/// The full factorial of the given values.
pub fn points(rubber: &[f64], stress: &[f64], variants: &[Variant], seeds: &[u64]) -> Vec<Point> {
    let mut v = Vec::new();
    for &variant in variants {
        for &s in stress {
            for &w in rubber {
                for &seed in seeds {
                    v.push(Point {
                        rubber: w,
                        stress: s,
                        variant,
                        seed,
                    });
                }
            }
        }
    }
    v
}

/// The job file: one command per line; `source` is the `shear` argument naming the run file or
/// preset (e.g. `--preset mini` or a path).
pub fn job_file(program: &str, source: &str, out: &Path, pts: &[Point]) -> String {
    let mut t = String::new();
    for p in pts {
        let _ = writeln!(
            t,
            "{program} shear {source} --rubber {} --stress {}Pa --variant {} --seed {} --out {}",
            p.rubber,
            p.stress,
            p.variant.key(),
            p.seed,
            out.join(p.name()).display()
        );
    }
    t
}

/// A finished run read back from its folder.
#[derive(Debug, Clone)]
pub struct Finished {
    pub dir: PathBuf,
    pub summary: serde_json::Value,
    /// Columns of shear.csv by header name.
    pub columns: Vec<(String, Vec<f64>)>,
}

impl Finished {
    pub fn col(&self, name: &str) -> Vec<f64> {
        self.columns
            .iter()
            .find(|c| c.0 == name)
            .map(|c| c.1.clone())
            .unwrap_or_default()
    }
    fn num(&self, key: &str) -> f64 {
        self.summary
            .get(key)
            .and_then(|v| v.as_f64())
            .unwrap_or(f64::NAN)
    }
    fn text(&self, key: &str) -> String {
        self.summary
            .get(key)
            .and_then(|v| v.as_str())
            .unwrap_or("")
            .to_string()
    }
}

/// Reads one run folder (`summary.json` and `shear.csv`).
pub fn read_run(dir: &Path) -> Result<Finished, String> {
    let sp = dir.join("summary.json");
    let text =
        std::fs::read_to_string(&sp).map_err(|e| format!("{}: cannot read: {e}", sp.display()))?;
    let summary: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| format!("{}: not a run summary: {e}", sp.display()))?;
    let cp = dir.join("shear.csv");
    let mut rd =
        csv::Reader::from_path(&cp).map_err(|e| format!("{}: cannot read: {e}", cp.display()))?;
    let header: Vec<String> = rd
        .headers()
        .map_err(|e| format!("{}: {e}", cp.display()))?
        .iter()
        .map(String::from)
        .collect();
    if header.first().map(String::as_str) != Some(HEADER[0]) {
        return Err(format!(
            "{}: expected the shear.csv columns ({} …), got {:?}",
            cp.display(),
            HEADER[0],
            header.first()
        ));
    }
    let mut cols: Vec<Vec<f64>> = vec![Vec::new(); header.len()];
    for (line, rec) in rd.records().enumerate() {
        let rec = rec.map_err(|e| format!("{}: line {}: {e}", cp.display(), line + 2))?;
        for (k, f) in rec.iter().enumerate() {
            let v: f64 = f.parse().map_err(|_| {
                format!(
                    "{}: line {}: column '{}': expected a number, got '{f}'",
                    cp.display(),
                    line + 2,
                    header[k]
                )
            })?;
            if k < cols.len() {
                cols[k].push(v);
            }
        }
    }
    Ok(Finished {
        dir: dir.to_path_buf(),
        summary,
        columns: header.into_iter().zip(cols).collect(),
    })
}

/// Gathers every run folder under `out` that has a summary; writes `summary.csv` and the
/// comparison plots into `out`. Returns the table as text.
pub fn collect(out: &Path) -> Result<String, String> {
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(out)
        .map_err(|e| format!("{}: cannot list: {e}", out.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("summary.json").is_file())
        .collect();
    dirs.sort();
    if dirs.is_empty() {
        return Err(format!(
            "{}: no finished run (no */summary.json)",
            out.display()
        ));
    }
    let runs: Vec<Finished> = dirs.iter().map(|d| read_run(d)).collect::<Result<_, _>>()?;
    let keys = [
        "variant",
        "rubber_fraction",
        "normal_stress_pa",
        "seed",
        "peak_tau_pa",
        "strain_at_peak",
        "residual_tau_pa",
        "peak_friction_angle_deg",
        "dilation_angle_deg",
        "final_volumetric_strain",
        "anisotropy_final",
        "coordination_start",
        "coordination_end",
        "fibre_bending_angle_start_deg",
        "fibre_bending_angle_end_deg",
    ];
    let mut csv = String::from("run,");
    csv.push_str(&keys.join(","));
    csv.push_str(",strong_SS,strong_SR,strong_RR\n");
    let mut table = format!(
        "{:<44} {:>8} {:>10} {:>9} {:>9} {:>8} {:>8}\n",
        "run", "peak kPa", "γ_peak %", "res kPa", "φ_peak °", "ψ °", "εv_end %"
    );
    for r in &runs {
        let name = r
            .dir
            .file_name()
            .map(|s| s.to_string_lossy().to_string())
            .unwrap_or_default();
        csv.push_str(&name);
        for k in keys {
            if k == "variant" {
                let _ = write!(csv, ",{}", r.text(k));
            } else {
                let _ = write!(csv, ",{:e}", r.num(k));
            }
        }
        let shares: Vec<f64> = r
            .summary
            .get("strong_share_final")
            .and_then(|v| v.as_array())
            .map(|a| a.iter().map(|x| x.as_f64().unwrap_or(f64::NAN)).collect())
            .unwrap_or_else(|| vec![f64::NAN; 3]);
        for s in &shares {
            let _ = write!(csv, ",{s:e}");
        }
        csv.push('\n');
        let _ = writeln!(
            table,
            "{:<44} {:>8.2} {:>10.2} {:>9.2} {:>9.2} {:>8.2} {:>8.3}",
            name,
            r.num("peak_tau_pa") / 1e3,
            100.0 * r.num("strain_at_peak"),
            r.num("residual_tau_pa") / 1e3,
            r.num("peak_friction_angle_deg"),
            r.num("dilation_angle_deg"),
            100.0 * r.num("final_volumetric_strain"),
        );
    }
    let p = out.join("summary.csv");
    write_atomic(&p, csv.as_bytes()).map_err(|e| format!("{}: {e}", p.display()))?;
    plots(out, &runs)?;
    Ok(table)
}

fn label(r: &Finished) -> String {
    format!(
        "{:.0} % rubber, {:.0} kPa, {}",
        100.0 * r.num("rubber_fraction"),
        r.num("normal_stress_pa") / 1e3,
        r.text("variant")
    )
}

/// Families of curves (one plot per normal stress and variant), and the strong-contact bars.
fn plots(out: &Path, runs: &[Finished]) -> Result<(), String> {
    let mut groups: Vec<(String, f64)> = runs
        .iter()
        .map(|r| (r.text("variant"), r.num("normal_stress_pa")))
        .collect();
    groups.sort_by(|a, b| a.0.cmp(&b.0).then(a.1.total_cmp(&b.1)));
    groups.dedup();
    let gx = "shear strain u/D [%]";
    for (variant, stress) in &groups {
        let members: Vec<&Finished> = runs
            .iter()
            .filter(|r| &r.text("variant") == variant && r.num("normal_stress_pa") == *stress)
            .collect();
        let series = |col: &str, scale: f64| -> Vec<Series> {
            members
                .iter()
                .map(|r| Series {
                    label: label(r),
                    x: r.col("shear_strain").iter().map(|g| 100.0 * g).collect(),
                    y: r.col(col).iter().map(|v| v * scale).collect(),
                })
                .collect()
        };
        let tag = format!("{variant}_{:.0}kPa", stress / 1e3);
        for (file, col, scale, y) in [
            ("tau", "tau_Pa", 1e-3, "shear stress τ [kPa]"),
            (
                "volumetric",
                "volumetric_strain_dilation_positive",
                100.0,
                "volumetric strain [%] (dilation +)",
            ),
            (
                "bending",
                "fibre_mean_bending_angle_deg",
                1.0,
                "fibre mean bending angle ᾱ [°]",
            ),
            (
                "coordination",
                "coordination_particles",
                1.0,
                "coordination number",
            ),
        ] {
            let p = out.join(format!("{file}_{tag}.png"));
            plot::write_line_plot(
                &p,
                &LinePlot {
                    title: &format!("{variant}, σn = {:.0} kPa", stress / 1e3),
                    x_label: gx,
                    y_label: y,
                    series: &series(col, scale),
                },
            )
            .map_err(|e| e.to_string())?;
        }
    }
    let names: Vec<String> = runs
        .iter()
        .map(|r| {
            format!(
                "{:.0}%/{:.0}/{}",
                100.0 * r.num("rubber_fraction"),
                r.num("normal_stress_pa") / 1e3,
                &r.text("variant")[..1]
            )
        })
        .collect();
    let share = |k: usize| -> Vec<f64> {
        runs.iter()
            .map(|r| {
                r.summary
                    .get("strong_share_final")
                    .and_then(|v| v.get(k))
                    .and_then(|x| x.as_f64())
                    .unwrap_or(f64::NAN)
            })
            .collect()
    };
    plot_more::write_bars(
        &out.join("strong_contacts.png"),
        "share of strong contacts at the end of shearing (rubber % / σn kPa / variant)",
        "share",
        &names,
        &[
            ("S–S".into(), share(0)),
            ("S–R".into(), share(1)),
            ("R–R".into(), share(2)),
        ],
    )
    .map_err(|e| e.to_string())
}
