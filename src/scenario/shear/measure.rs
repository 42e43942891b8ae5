//! The rows of `shear.csv`: macro quantities from the walls, micro descriptors from the contacts.

use super::specimen::{BodyInfo, BoxWalls};
use crate::analysis::{fabric, fibre};
use crate::engine::wall::WallShape;
use crate::engine::world::World;

/// One recorded instant of the shear stage.
#[derive(Debug, Clone, Copy, serde::Serialize, serde::Deserialize)]
pub struct Row {
    pub step: u64,
    pub time: f64,
    pub shear_displacement: f64,
    pub shear_strain: f64,
    /// x force of the grains on the fixed upper ring over the nominal area, Pa.
    pub tau: f64,
    /// The same from the moving lower half (ring, rim and bottom plate), Pa.
    pub tau_lower: f64,
    /// `tau` over the overlap area of the two rings' circles, Pa.
    pub tau_area_corrected: f64,
    pub sigma_n: f64,
    pub plate_rise: f64,
    /// `Δh/h₀`, dilation positive.
    pub volumetric_strain: f64,
    /// Particles (grains and whole fibres) per particle in contact, `2·N_c/N_p`.
    pub coordination: f64,
    pub contacts: usize,
    pub strong_ss: f64,
    pub strong_sr: f64,
    pub strong_rr: f64,
    pub anisotropy: f64,
    pub major_inclination_deg: f64,
    pub fibre_length_ratio: f64,
    pub fibre_bending_angle_deg: f64,
    pub fibre_a_t: f64,
    pub fibre_r_tc: f64,
    pub kinetic_energy: f64,
}

/// Column names of [`Row`] in `shear.csv`, with units and the sign convention.
pub const HEADER: [&str; 22] = [
    "step",
    "time_s",
    "shear_displacement_m",
    "shear_strain",
    "tau_Pa",
    "tau_lower_half_Pa",
    "tau_area_corrected_Pa",
    "sigma_n_Pa",
    "top_plate_rise_m",
    "volumetric_strain_dilation_positive",
    "coordination_particles",
    "contacts",
    "strong_share_SS",
    "strong_share_SR",
    "strong_share_RR",
    "fabric_anisotropy",
    "fabric_major_inclination_deg",
    "fibre_length_ratio",
    "fibre_mean_bending_angle_deg",
    "fibre_A_T",
    "fibre_R_TC",
    "kinetic_energy_J",
];

impl Row {
    pub fn values(&self) -> [f64; 22] {
        [
            self.step as f64,
            self.time,
            self.shear_displacement,
            self.shear_strain,
            self.tau,
            self.tau_lower,
            self.tau_area_corrected,
            self.sigma_n,
            self.plate_rise,
            self.volumetric_strain,
            self.coordination,
            self.contacts as f64,
            self.strong_ss,
            self.strong_sr,
            self.strong_rr,
            self.anisotropy,
            self.major_inclination_deg,
            self.fibre_length_ratio,
            self.fibre_bending_angle_deg,
            self.fibre_a_t,
            self.fibre_r_tc,
            self.kinetic_energy,
        ]
    }
}

/// Largest servo deviation ([`ServoStats::max_window_deviation`]) of a usable run. Healthy runs
/// hold σn to 0.1–2 % (the mini preset 0.12 %, the micro preset ≲ 1 %); a run off by more than
/// this did not carry the normal stress it was asked to (e.g. viscous damping β = 0.45 at micro
/// scale left one specimen loose and moving, 167 % off, τ ≈ 0), and its τ is not a result.
pub const SERVO_USABLE: f64 = 0.10;

impl ServoStats {
    /// Whether the run carried its normal stress (see [`SERVO_USABLE`]; NaN — no shear rows —
    /// is not usable either).
    pub fn usable(&self) -> bool {
        self.max_window_deviation <= SERVO_USABLE
    }
}

/// How well the servo held σn during shearing.
#[derive(Debug, Clone, Copy, serde::Serialize)]
pub struct ServoStats {
    /// Largest relative deviation of the plate force averaged over each row interval of
    /// `shear.csv` (`run.record_every_strain`: the resolution at which the curve is read).
    pub max_window_deviation: f64,
    /// RMS of the instantaneous relative deviation.
    pub rms_deviation: f64,
    /// Mean relative deviation over the whole shear.
    pub mean_deviation: f64,
}

#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Probe {
    walls: BoxWalls,
    area: f64,
    diameter: f64,
    h0: f64,
    z0: Option<f64>,
    sand: u16,
    rubber: u16,
    /// Particle id of each body (a fibre's spheres share one).
    particle: Vec<u32>,
    particles: usize,
    /// Sums since the last row: upper-ring x force, lower-half x force, plate force, steps.
    acc: (f64, f64, f64, u64),
}

impl Probe {
    pub fn new(
        walls: &BoxWalls,
        area: f64,
        diameter: f64,
        h0: f64,
        sand: u16,
        rubber: u16,
        bodies: &[BodyInfo],
    ) -> Self {
        Probe {
            walls: *walls,
            area,
            diameter,
            h0,
            z0: None,
            sand,
            rubber,
            particle: Vec::new(),
            particles: bodies.len(),
            acc: (0.0, 0.0, 0.0, 0),
        }
    }

    fn particles_of(&mut self, w: &World) {
        if self.particle.len() == w.state.bodies.len() {
            return;
        }
        let nb = w.state.bodies.len();
        let mut p: Vec<u32> = (0..nb as u32).collect();
        let sp = &w.state.spheres;
        for f in &w.fibres {
            let b0 = sp.body[f.first_sphere as usize];
            for s in f.first_sphere..f.first_sphere + f.spheres {
                p[sp.body[s as usize] as usize] = b0;
            }
        }
        // Renumber densely.
        let mut ids: Vec<u32> = p.clone();
        ids.sort_unstable();
        ids.dedup();
        for x in p.iter_mut() {
            *x = ids.binary_search(x).expect("present") as u32;
        }
        self.particles = ids.len();
        self.particle = p;
    }

    /// `2·N_c/N_p` over particles (a fibre is one particle; contacts inside it do not count).
    fn coordination(&mut self, w: &World) -> f64 {
        self.particles_of(w);
        let body = &w.state.spheres.body;
        let mut pairs: Vec<(u32, u32)> = w
            .contacts
            .pairs
            .iter()
            .zip(w.contacts.gates())
            .filter(|(_, g)| g.active)
            .filter_map(|(&(i, j), _)| {
                let a = self.particle[body[i as usize] as usize];
                let b = self.particle[body[j as usize] as usize];
                (a != b).then_some((a.min(b), a.max(b)))
            })
            .collect();
        pairs.sort_unstable();
        pairs.dedup();
        2.0 * pairs.len() as f64 / self.particles.max(1) as f64
    }

    fn plate(&self, w: &World) -> f64 {
        match &w.walls[self.walls.top].shape {
            WallShape::Plane { point, .. } => point.z,
            _ => f64::NAN,
        }
    }

    fn wall_forces(&self, w: &World) -> (f64, f64, f64) {
        let fx_up: f64 = self.walls.upper().iter().map(|&k| w.walls[k].force.x).sum();
        let fx_low: f64 = -self
            .walls
            .lower()
            .iter()
            .map(|&k| w.walls[k].force.x)
            .sum::<f64>();
        (fx_up, fx_low, w.walls[self.walls.top].force.z)
    }

    /// Adds this step's wall forces to the means of the next row (call every step, after
    /// `compute_forces`).
    pub fn accumulate(&mut self, w: &World) {
        let (a, b, c) = self.wall_forces(w);
        self.acc = (
            self.acc.0 + a,
            self.acc.1 + b,
            self.acc.2 + c,
            self.acc.3 + 1,
        );
    }

    /// The row at the current instant (between `compute_forces` and `integrate`). The wall
    /// forces (τ, σn) are the means over the steps since the previous row, as a load cell
    /// averages (a single instant can catch one grain's impact on a ring); positions, contacts
    /// and fibres are those of the instant.
    pub fn row(&mut self, w: &World) -> Row {
        let z = self.plate(w);
        let z0 = *self.z0.get_or_insert(z);
        let u = w.walls[self.walls.lower_ring].displacement.x;
        let (fx_up, fx_low, fz) = if self.acc.3 > 0 {
            let n = self.acc.3 as f64;
            (self.acc.0 / n, self.acc.1 / n, self.acc.2 / n)
        } else {
            self.wall_forces(w)
        };
        self.acc = (0.0, 0.0, 0.0, 0);
        let r = 0.5 * self.diameter;
        // Overlap of two circles of radius r whose centres are |u| apart.
        let a = u.abs().min(2.0 * r);
        let overlap = 2.0 * r * r * (a / (2.0 * r)).acos() - 0.5 * a * (4.0 * r * r - a * a).sqrt();
        let samples = fabric::samples(w);
        let pairs = [
            (self.sand, self.sand),
            (self.sand, self.rubber),
            (self.rubber, self.rubber),
        ];
        let st = fabric::strong(&samples, &pairs);
        let fb = fabric::fabric(&samples);
        let fd = fibre::descriptors(w);
        Row {
            step: w.step,
            time: w.time,
            shear_displacement: u,
            shear_strain: u / self.diameter,
            tau: fx_up / self.area,
            tau_lower: fx_low / self.area,
            tau_area_corrected: fx_up / overlap,
            sigma_n: fz / self.area,
            plate_rise: z - z0,
            volumetric_strain: (z - z0) / self.h0,
            coordination: self.coordination(w),
            contacts: samples.len(),
            strong_ss: st.shares[0].1,
            strong_sr: st.shares[1].1,
            strong_rr: st.shares[2].1,
            anisotropy: fb.anisotropy,
            major_inclination_deg: fb.major_inclination_deg,
            fibre_length_ratio: fd.length_ratio,
            fibre_bending_angle_deg: fd.mean_bending_angle,
            fibre_a_t: fd.a_t,
            fibre_r_tc: fd.r_tc,
            kinetic_energy: w.kinetic_energy_now(),
        }
    }
}

/// How well the servo holds the plate force: running sums over every step of the shear, so the
/// memory does not grow with the run's length (the paper preset has ~10⁷ steps).
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct ServoTally {
    target: f64,
    /// Steps per window (the row interval) for the window-mean deviation.
    window: u64,
    n: u64,
    sum: f64,
    sum_sq_dev: f64,
    win_sum: f64,
    win_n: u64,
    max_window_dev: f64,
}

impl ServoTally {
    pub fn new(target: f64, window: u64) -> Self {
        ServoTally {
            target,
            window: window.max(1),
            n: 0,
            sum: 0.0,
            sum_sq_dev: 0.0,
            win_sum: 0.0,
            win_n: 0,
            max_window_dev: 0.0,
        }
    }

    /// Records the plate force of this step.
    pub fn sample(&mut self, w: &World, top: usize) {
        let f = w.walls[top].force.z;
        self.n += 1;
        self.sum += f;
        self.sum_sq_dev += ((f - self.target) / self.target).powi(2);
        self.win_sum += f;
        self.win_n += 1;
        if self.win_n == self.window {
            self.close_window();
        }
    }

    fn close_window(&mut self) {
        if self.win_n > 0 {
            let m = self.win_sum / self.win_n as f64;
            self.max_window_dev = self
                .max_window_dev
                .max(((m - self.target) / self.target).abs());
        }
        self.win_sum = 0.0;
        self.win_n = 0;
    }

    /// The deviations so far (a last, partial window counts as a window).
    pub fn stats(&self) -> ServoStats {
        if self.n == 0 {
            return ServoStats {
                max_window_deviation: f64::NAN,
                rms_deviation: f64::NAN,
                mean_deviation: f64::NAN,
            };
        }
        let mut t = self.clone();
        t.close_window();
        ServoStats {
            max_window_deviation: t.max_window_dev,
            rms_deviation: (self.sum_sq_dev / self.n as f64).sqrt(),
            mean_deviation: self.sum / self.n as f64 / self.target - 1.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats(dev: f64) -> ServoStats {
        ServoStats {
            max_window_deviation: dev,
            rms_deviation: dev,
            mean_deviation: 0.0,
        }
    }

    #[test]
    fn a_run_is_usable_only_when_the_servo_held() {
        // Healthy runs (mini 0.12 %, 10 mm box 0.87 %) and the limit itself are usable; the
        // loose viscous specimen (167 %) and a run without shear rows (NaN) are not.
        assert!(stats(0.0012).usable());
        assert!(stats(0.0087).usable());
        assert!(stats(SERVO_USABLE).usable());
        assert!(!stats(1.67).usable());
        assert!(!stats(f64::NAN).usable());
    }
}
