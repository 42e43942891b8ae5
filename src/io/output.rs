//! The run folder: `manifest.json`, `scenario.toml`, `history.csv`, `series.pvd` and `vtk/`.
//!
//! Field names follow what YADE/LIGGGHTS users know: `radius`, `id` (body), `mat`, `v`
//! (velocity), `w` (angular velocity), `disp` (displacement of the body centre), `f_n`, `f_t`,
//! `force`; see the README for the full list.

use super::atomic::{self, IoError};
use super::vtk::{self, Field, PvdSeries, VtkError};
use crate::engine::wall::WallShape;
use crate::engine::world::World;
use crate::engine::Vec3;
use std::io::Write;
use std::path::{Path, PathBuf};

#[derive(Debug, thiserror::Error)]
pub enum OutputError {
    #[error("run folder '{0}' already exists: choose another --out or pass --force to replace it")]
    Exists(PathBuf),
    #[error("cannot create run folder '{path}': {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error(transparent)]
    Io(#[from] IoError),
    #[error(transparent)]
    Vtk(#[from] VtkError),
    #[error("cannot write '{path}': {source}")]
    Write {
        path: PathBuf,
        source: std::io::Error,
    },
    #[error("{blowup}; the outputs up to that step are kept in '{}'", dir.display())]
    BlowUp {
        dir: PathBuf,
        blowup: Box<crate::engine::health::BlowUp>,
    },
}

/// What goes into `manifest.json`.
#[derive(Debug, Clone, serde::Serialize)]
pub struct Manifest {
    pub program: String,
    pub version: String,
    pub git_commit: String,
    pub scenario: String,
    pub seed: u64,
    pub threads: usize,
    pub dt: f64,
    pub dt_critical: f64,
    pub steps: u64,
    pub started: String,
}

/// Where a [`RunWriter`] was when a checkpoint was taken.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct WriterState {
    pub history_bytes: u64,
    pub frame: usize,
    pub rows: u64,
    pub pvd: Vec<vtk::PvdEntry>,
}

/// Writes one run's outputs.
pub struct RunWriter {
    dir: PathBuf,
    history: Option<std::io::BufWriter<std::fs::File>>,
    history_path: PathBuf,
    pvd: PvdSeries,
    frame: usize,
    rows: u64,
}

/// Prepares an empty run folder (refusing an existing one unless `force`).
pub fn prepare_dir(dir: &Path, force: bool) -> Result<(), OutputError> {
    if dir.exists() {
        if !force {
            return Err(OutputError::Exists(dir.to_path_buf()));
        }
        std::fs::remove_dir_all(dir).map_err(|source| OutputError::Create {
            path: dir.to_path_buf(),
            source,
        })?;
    }
    std::fs::create_dir_all(dir.join("vtk")).map_err(|source| OutputError::Create {
        path: dir.to_path_buf(),
        source,
    })
}

/// Header of `history.csv`, with units.
pub fn history_header(world: &World) -> Vec<String> {
    let mut h: Vec<String> = [
        "time_s",
        "step",
        "kinetic_energy_J",
        "elastic_energy_J",
        "potential_energy_J",
        "contacts",
        "coordination",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for w in &world.walls {
        for q in [
            "fx_N", "fy_N", "fz_N", "mx_Nm", "my_Nm", "mz_Nm", "ux_m", "uy_m", "uz_m",
        ] {
            h.push(format!("{}_{q}", w.name));
        }
    }
    h
}

/// One row of `history.csv`, at the instant of the last [`World::compute_forces`].
pub fn history_row(world: &World) -> Vec<f64> {
    let mut r = vec![
        world.time,
        world.step as f64,
        world.kinetic_energy_now(),
        world.elastic_energy(),
        world.potential_energy(),
        world.contact_count() as f64,
        world.coordination(),
    ];
    for w in &world.walls {
        r.extend(w.force.iter());
        r.extend(w.moment.iter());
        r.extend(w.displacement.iter());
    }
    if !world.fibres.is_empty() {
        let d = crate::analysis::fibre::descriptors(world);
        r.extend([d.length_ratio, d.mean_bending_angle, d.a_t, d.r_tc]);
    }
    r
}

impl RunWriter {
    /// Creates the folder contents: manifest, scenario copy, history header.
    pub fn create(
        dir: &Path,
        manifest: &Manifest,
        scenario_text: &str,
        world: &World,
    ) -> Result<Self, OutputError> {
        let m = serde_json::to_string_pretty(manifest).expect("manifest serialises");
        atomic::write_atomic(&dir.join("manifest.json"), m.as_bytes())?;
        atomic::write_atomic(&dir.join("scenario.toml"), scenario_text.as_bytes())?;
        let history_path = dir.join("history.csv");
        let f = std::fs::File::create(&history_path).map_err(|source| OutputError::Write {
            path: history_path.clone(),
            source,
        })?;
        let mut w = RunWriter {
            dir: dir.to_path_buf(),
            history: Some(std::io::BufWriter::new(f)),
            history_path,
            pvd: PvdSeries::new(&dir.join("series.pvd")),
            frame: 0,
            rows: 0,
        };
        let header = history_header(world).join(",");
        w.write_line(&header)?;
        Ok(w)
    }

    fn write_line(&mut self, line: &str) -> Result<(), OutputError> {
        let path = self.history_path.clone();
        let h = self.history.as_mut().expect("open until finish");
        writeln!(h, "{line}").map_err(|source| OutputError::Write { path, source })
    }

    /// Appends a history row (whole lines only; flushed every 64 rows and at the end).
    pub fn history(&mut self, world: &World) -> Result<(), OutputError> {
        let row = history_row(world);
        let line: Vec<String> = row.iter().map(|v| format!("{v:e}")).collect();
        self.write_line(&line.join(","))?;
        self.rows += 1;
        if self.rows.is_multiple_of(64) {
            let path = self.history_path.clone();
            self.history
                .as_mut()
                .expect("open")
                .flush()
                .map_err(|source| OutputError::Write { path, source })?;
        }
        Ok(())
    }

    /// Writes a VTK frame of the world at the instant of the last [`World::compute_forces`].
    pub fn frame(&mut self, world: &World) -> Result<(), OutputError> {
        let k = self.frame;
        let vtkdir = self.dir.join("vtk");
        let t = world.time;
        let files = write_frame(world, &vtkdir, k)?;
        for (part, (name, file)) in files.iter().enumerate() {
            self.pvd.add(t, part as u32, name, &format!("vtk/{file}"));
        }
        self.pvd.write()?;
        self.frame += 1;
        Ok(())
    }

    /// Flushes the history and returns what a checkpoint needs to reopen the writer at this
    /// point ([`RunWriter::reopen`]).
    pub fn state(&mut self) -> Result<WriterState, OutputError> {
        let path = self.history_path.clone();
        let h = self.history.as_mut().expect("open until finish");
        h.flush().map_err(|source| OutputError::Write {
            path: path.clone(),
            source,
        })?;
        let bytes = h
            .get_ref()
            .metadata()
            .map_err(|source| OutputError::Write { path, source })?
            .len();
        Ok(WriterState {
            history_bytes: bytes,
            frame: self.frame,
            rows: self.rows,
            pvd: self.pvd.entries().to_vec(),
        })
    }

    /// Reopens the writer of the run folder `dir` where `st` was taken: `history.csv` is cut
    /// back to the rows written then (a killed run may have written more), the VTK series
    /// continues from the same frame.
    pub fn reopen(dir: &Path, st: &WriterState) -> Result<Self, OutputError> {
        let history_path = dir.join("history.csv");
        let err = |source| OutputError::Write {
            path: history_path.clone(),
            source,
        };
        let f = std::fs::OpenOptions::new()
            .write(true)
            .open(&history_path)
            .map_err(err)?;
        let len = f.metadata().map_err(err)?.len();
        if len < st.history_bytes {
            return Err(err(std::io::Error::other(format!(
                "has {len} bytes, fewer than the {} the checkpoint recorded: it was changed after the run was killed",
                st.history_bytes
            ))));
        }
        f.set_len(st.history_bytes).map_err(err)?;
        let mut f = f;
        std::io::Seek::seek(&mut f, std::io::SeekFrom::End(0)).map_err(err)?;
        let mut pvd = PvdSeries::new(&dir.join("series.pvd"));
        for e in &st.pvd {
            pvd.add(e.time, e.part, &e.name, &e.file);
        }
        Ok(RunWriter {
            dir: dir.to_path_buf(),
            history: Some(std::io::BufWriter::new(f)),
            history_path,
            pvd,
            frame: st.frame,
            rows: st.rows,
        })
    }

    /// Flushes the history.
    pub fn finish(mut self) -> Result<PathBuf, OutputError> {
        let path = self.history_path.clone();
        if let Some(mut h) = self.history.take() {
            h.flush()
                .map_err(|source| OutputError::Write { path, source })?;
        }
        Ok(self.dir.clone())
    }
}

fn arr(v: &Vec3) -> [f64; 3] {
    [v.x, v.y, v.z]
}

/// Writes spheres, contacts, clumps and walls of frame `k`; returns `(block name, file name)`.
pub fn write_frame(
    world: &World,
    dir: &Path,
    k: usize,
) -> Result<Vec<(String, String)>, OutputError> {
    let st = &world.state;
    let sp = &st.spheres;
    let bd = &st.bodies;
    let mut out = Vec::new();
    // Spheres.
    let pts: Vec<[f64; 3]> = sp.pos.iter().map(arr).collect();
    let body = |s: usize| sp.body[s] as usize;
    let fields = vec![
        Field::scalar("radius", sp.radius.clone()),
        Field::int("id", sp.body.iter().map(|&b| b as i64).collect()),
        Field::int("mat", sp.material.iter().map(|&m| m as i64).collect()),
        Field::vector("v", sp.vel.iter().map(arr).collect()),
        Field::vector(
            "w",
            (0..sp.len()).map(|s| arr(&bd.omega[body(s)])).collect(),
        ),
        Field::vector(
            "disp",
            (0..sp.len())
                .map(|s| arr(&(bd.pos[body(s)] - bd.pos0[body(s)])))
                .collect(),
        ),
        Field::vector("force", sp.force.iter().map(arr).collect()),
    ];
    let name = format!("spheres_{k:06}.vtu");
    vtk::write_points_vtu(&dir.join(&name), &pts, &fields)?;
    out.push(("spheres".to_string(), name));
    // Contacts as lines between sphere centres (force chains).
    let mut cpts = Vec::new();
    let mut lines = Vec::new();
    let (mut f_n, mut f_t, mut force, mut kind) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for (((&(i, j), h), o), g) in world
        .contacts
        .pairs
        .iter()
        .zip(&world.contacts.hist)
        .zip(&world.contacts.out)
        .zip(world.contacts.gates())
    {
        if !g.active {
            continue;
        }
        let n = cpts.len() as u32;
        cpts.push(arr(&sp.pos[i as usize]));
        cpts.push(arr(&sp.pos[j as usize]));
        lines.push(vec![n, n + 1]);
        f_n.push(o.fn_mag);
        f_t.push(h.shear.norm());
        force.push(arr(&o.force));
        let (a, b) = (sp.material[i as usize], sp.material[j as usize]);
        kind.push((a.min(b) as i64) * 100 + a.max(b) as i64);
    }
    let name = format!("contacts_{k:06}.vtp");
    vtk::write_lines_vtp(
        &dir.join(&name),
        &cpts,
        &lines,
        &[],
        &[
            Field::scalar("f_n", f_n),
            Field::scalar("f_t", f_t),
            Field::vector("force", force),
            Field::int("pair_kind", kind),
        ],
    )?;
    out.push(("contacts".to_string(), name));
    // Clumps.
    let clumps: Vec<usize> = (0..bd.len()).filter(|&b| bd.is_clump(b)).collect();
    if !clumps.is_empty() {
        let pts: Vec<[f64; 3]> = clumps.iter().map(|&b| arr(&bd.pos[b])).collect();
        let q: Vec<[f64; 3]> = clumps
            .iter()
            .map(|&b| arr(&bd.ori[b].scaled_axis()))
            .collect();
        let fields = vec![
            Field::int("id", clumps.iter().map(|&b| b as i64).collect()),
            Field::scalar("mass", clumps.iter().map(|&b| bd.mass[b]).collect()),
            Field::vector(
                "inertia",
                clumps.iter().map(|&b| arr(&bd.inertia[b])).collect(),
            ),
            Field::vector("rotation_vector", q),
            Field::scalar("ori_w", clumps.iter().map(|&b| bd.ori[b].w).collect()),
            Field::vector(
                "ori_xyz",
                clumps.iter().map(|&b| arr(&bd.ori[b].imag())).collect(),
            ),
            Field::vector("v", clumps.iter().map(|&b| arr(&bd.vel[b])).collect()),
            Field::vector("w", clumps.iter().map(|&b| arr(&bd.omega[b])).collect()),
        ];
        let name = format!("clumps_{k:06}.vtu");
        vtk::write_points_vtu(&dir.join(&name), &pts, &fields)?;
        out.push(("clumps".to_string(), name));
    }
    // Fibres as polylines through their sphere centres.
    if !world.fibres.is_empty() {
        let states = crate::analysis::fibre::fibre_states(world);
        let mut fpts = Vec::new();
        let mut lines = Vec::new();
        let (mut angle, mut force) = (Vec::new(), Vec::new());
        let (mut fid, mut ratio, mut mean_angle) = (Vec::new(), Vec::new(), Vec::new());
        for (fi, (f, st)) in world.fibres.iter().zip(&states).enumerate() {
            let start = fpts.len() as u32;
            let n = f.spheres as usize;
            for q in 0..n {
                fpts.push(arr(&sp.pos[f.first_sphere as usize + q]));
                angle.push(st.vertex_angles[q]);
                // Vertex value: mean internal axial force of the adjacent bonds.
                let a = &st.axial_forces;
                let v = match q {
                    0 => a[0],
                    q if q == n - 1 => a[n - 2],
                    q => 0.5 * (a[q - 1] + a[q]),
                };
                force.push(v);
            }
            lines.push((start..start + n as u32).collect());
            fid.push(fi as i64);
            ratio.push(st.length_ratio);
            mean_angle.push(st.mean_bending_angle);
        }
        let name = format!("fibres_{k:06}.vtp");
        vtk::write_lines_vtp(
            &dir.join(&name),
            &fpts,
            &lines,
            &[
                Field::scalar("bending_angle_deg", angle),
                Field::scalar("bond_force", force),
            ],
            &[
                Field::int("fibre", fid),
                Field::scalar("length_ratio", ratio),
                Field::scalar("mean_bending_angle_deg", mean_angle),
            ],
        )?;
        out.push(("fibres".to_string(), name));
    }
    // Walls as surfaces.
    if !world.walls.is_empty() {
        let (lo, hi) = bounds(world);
        let mut wpts = Vec::new();
        let mut polys = Vec::new();
        let (mut wf, mut wid) = (Vec::new(), Vec::new());
        for (wi, w) in world.walls.iter().enumerate() {
            let start = wpts.len() as u32;
            match &w.shape {
                WallShape::Plane { point, normal } => {
                    let size = (hi - lo).norm().max(1e-6);
                    let (t1, t2) = crate::engine::wall::tangent_basis(normal);
                    // Centre the drawn patch on the projection of the particle bounds' centre.
                    let mid = 0.5 * (lo + hi);
                    let c = mid - normal * (mid - point).dot(normal);
                    for (a, b) in [(-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (-1.0, 1.0)] {
                        wpts.push(arr(&(c + (t1 * a + t2 * b) * (0.5 * size))));
                    }
                    polys.push(vec![start, start + 1, start + 2, start + 3]);
                    wf.push(arr(&w.force));
                    wid.push(wi as i64);
                }
                WallShape::Cylinder {
                    base,
                    axis,
                    radius,
                    height,
                } => {
                    let (t1, t2) = crate::engine::wall::tangent_basis(axis);
                    let nseg = 48u32;
                    for s in 0..nseg {
                        let a = std::f64::consts::TAU * s as f64 / nseg as f64;
                        let r = (t1 * a.cos() + t2 * a.sin()) * *radius;
                        wpts.push(arr(&(base + r)));
                        wpts.push(arr(&(base + r + axis * *height)));
                    }
                    for s in 0..nseg {
                        let a0 = start + 2 * s;
                        let a1 = start + 2 * ((s + 1) % nseg);
                        polys.push(vec![a0, a1, a1 + 1, a0 + 1]);
                        wf.push(arr(&w.force));
                        wid.push(wi as i64);
                    }
                }
                WallShape::Annulus {
                    centre,
                    normal,
                    inner,
                    outer,
                } => {
                    let (t1, t2) = crate::engine::wall::tangent_basis(normal);
                    let nseg = 48u32;
                    for s in 0..nseg {
                        let a = std::f64::consts::TAU * s as f64 / nseg as f64;
                        let u = t1 * a.cos() + t2 * a.sin();
                        wpts.push(arr(&(centre + u * *inner)));
                        wpts.push(arr(&(centre + u * *outer)));
                    }
                    for s in 0..nseg {
                        let a0 = start + 2 * s;
                        let a1 = start + 2 * ((s + 1) % nseg);
                        polys.push(vec![a0, a1, a1 + 1, a0 + 1]);
                        wf.push(arr(&w.force));
                        wid.push(wi as i64);
                    }
                }
            }
        }
        let name = format!("walls_{k:06}.vtp");
        vtk::write_polys_vtp(
            &dir.join(&name),
            &wpts,
            &polys,
            &[Field::vector("force", wf), Field::int("wall", wid)],
        )?;
        out.push(("walls".to_string(), name));
    }
    Ok(out)
}

fn bounds(world: &World) -> (Vec3, Vec3) {
    let p = &world.state.spheres.pos;
    let mut lo = p.first().copied().unwrap_or_default();
    let mut hi = lo;
    for (x, r) in p.iter().zip(&world.state.spheres.radius) {
        lo = lo.inf(&x.add_scalar(-r));
        hi = hi.sup(&x.add_scalar(*r));
    }
    (lo, hi)
}
