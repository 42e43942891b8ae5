//! Probes: the quantities a cross-check case records, defined once and evaluated the same way by
//! our engine (here), by the YADE scripts (`yade_scripts/sandrubber_yade.py`, from the probe list
//! in `state.json`) and by the LIGGGHTS inputs (by hand, one variable per column).
//!
//! Every probe is read at the instant of step `n`, after the contact forces of step `n` and before
//! the integration that follows (YADE: a `PyRunner` between `InteractionLoop` and
//! `NewtonIntegrator`): positions and forces are those of `t_n = n·dt`, velocities are the leapfrog
//! half-step values `v(n−½)` unless the probe says "sync". Indices: `sphere` is the sphere id of
//! `state.json` (our sphere index), `body` the body id (our body index), `wall` the wall index.
//!
//! | kind | value |
//! |---|---|
//! | `contact_fn {a, b}` | `|F_n|` of the contact between spheres `a`, `b` (0 when not touching) |
//! | `contact_overlap {a, b}` | `r_a + r_b − |x_b − x_a|` (negative when apart) |
//! | `wall_force {wall, axis}` | component of the force the spheres exert on the wall |
//! | `wall_load {wall, axis}` | the same over the total weight `Σ m·|g|` of the bodies |
//! | `wall_stress {walls, axis, area}` | the component summed over the listed walls, over `area` (Pa for N, m²) |
//! | `wall_disp {wall, axis}` | displacement of the wall since the start |
//! | `disp {body, axis}` | `x(n) − x(0)` of the body centre of mass |
//! | `vel {body, axis}` | `v(n−½)` |
//! | `vel_sync {body, axis}` | `v(n) = ½(v(n−½) + v(n+½))`, the velocity-Verlet velocity (LIGGGHTS) |
//! | `omega {body, axis}` | global `ω(n−½)` |
//! | `omega_sync {body, axis}` | `ω(n) = ½(ω(n−½) + ω(n+½))` |
//! | `rot {body, comp}` | rotation since the start `ΔR = q(n)·q(0)⁻¹` as a quaternion `(w, x, y, z)`, sign with `w ≥ 0`; independent of the body-frame convention, so codes whose principal frames differ by a constant rotation agree |
//! | `body_force {body, axis}` | component of the contact, bond and external force on the body (gravity excluded; YADE: `O.forces.f`) |
//! | `body_torque {body, axis}` | component of the moment of those forces (and of bond and external moments) about the body's centre of mass (YADE: `O.forces.t`) |
//! | `contacts` | number of touching sphere–sphere contacts between different bodies |
//! | `coordination` | `Z = 2·N_c/N_b`, `N_c` touching pairs of bodies, `N_b` bodies (walls not counted) |
//! | `solid_fraction {lo, hi}` | sphere volume inside the box `[lo, hi]` (exact sphere–slab cuts in `z`, centres in `x`, `y`) over the box volume |
//! | `union_fraction {lo, hi, n}` | fraction of the `n[0]·n[1]·n[2]` cell centres `lo + (i + ½)·(hi − lo)/n` of the box that lie inside at least one sphere (`|p − c|² < r²`): the solid fraction of the *union* of the spheres, overlaps counted once (clump members overlap), on a fixed lattice |

use crate::engine::world::World;
use crate::engine::{Quat, Vec3};
use serde::{Deserialize, Serialize};

/// A Cartesian component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Axis {
    X,
    Y,
    Z,
}

impl Axis {
    pub fn index(self) -> usize {
        match self {
            Axis::X => 0,
            Axis::Y => 1,
            Axis::Z => 2,
        }
    }
}

/// A quaternion component.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum QComp {
    W,
    X,
    Y,
    Z,
}

/// One recorded quantity (see the module table).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Probe {
    ContactFn { a: usize, b: usize },
    ContactOverlap { a: usize, b: usize },
    WallForce { wall: usize, axis: Axis },
    WallLoad { wall: usize, axis: Axis },
    WallStress(WallSum),
    WallDisp { wall: usize, axis: Axis },
    Disp { body: usize, axis: Axis },
    Vel { body: usize, axis: Axis },
    VelSync { body: usize, axis: Axis },
    Omega { body: usize, axis: Axis },
    OmegaSync { body: usize, axis: Axis },
    Rot { body: usize, comp: QComp },
    BodyForce { body: usize, axis: Axis },
    BodyTorque { body: usize, axis: Axis },
    Contacts,
    Coordination,
    SolidFraction { lo: [f64; 3], hi: [f64; 3] },
    UnionFraction(Lattice),
}

/// The walls, component and area of a `wall_stress` probe (in `state.json` its fields sit next to
/// `kind`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WallSum {
    pub walls: Vec<usize>,
    pub axis: Axis,
    pub area: f64,
}

/// The box `[lo, hi]` and its `n[0] × n[1] × n[2]` cells of a `union_fraction` probe (in
/// `state.json` its fields sit next to `kind`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Lattice {
    pub lo: [f64; 3],
    pub hi: [f64; 3],
    pub n: [usize; 3],
}

/// A probe and the name of its history column (with its unit, e.g. `fn_N`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Column {
    pub name: String,
    pub probe: Probe,
    /// Axis label for plots, with units.
    pub label: String,
}

impl Column {
    pub fn new(name: &str, label: &str, probe: Probe) -> Self {
        Column {
            name: name.to_string(),
            probe,
            label: label.to_string(),
        }
    }
}

/// What a probe needs that the world does not keep: the initial orientations.
#[derive(Debug, Clone)]
pub struct Recorder {
    q0: Vec<Quat>,
    needs_sync: bool,
}

impl Recorder {
    /// Remembers the initial orientations of `world` (call before the first step).
    pub fn new(world: &World, columns: &[Column]) -> Self {
        Recorder {
            q0: world.state.bodies.ori.clone(),
            needs_sync: columns
                .iter()
                .any(|c| matches!(c.probe, Probe::VelSync { .. } | Probe::OmegaSync { .. })),
        }
    }

    /// Evaluates every column at the current instant (between `compute_forces` and `integrate`).
    pub fn row(&self, world: &World, columns: &[Column]) -> Vec<f64> {
        let sync = self.needs_sync.then(|| sync_velocities(world));
        columns
            .iter()
            .map(|c| self.value(world, &c.probe, sync.as_ref()))
            .collect()
    }

    fn value(&self, w: &World, p: &Probe, sync: Option<&(Vec<Vec3>, Vec<Vec3>)>) -> f64 {
        let b = &w.state.bodies;
        let sp = &w.state.spheres;
        let get = |v: &[Vec3], k: usize, a: Axis| v.get(k).map_or(f64::NAN, |x| x[a.index()]);
        match *p {
            Probe::WallStress(ref ws) => {
                let mut f = 0.0;
                for &k in &ws.walls {
                    let Some(x) = w.walls.get(k) else {
                        return f64::NAN;
                    };
                    f += x.force[ws.axis.index()];
                }
                f / ws.area
            }
            Probe::WallDisp { wall, axis } => w
                .walls
                .get(wall)
                .map_or(f64::NAN, |x| x.displacement[axis.index()]),
            Probe::ContactFn { a, b: bb } => {
                let key = (a.min(bb) as u32, a.max(bb) as u32);
                match w.contacts.pairs.binary_search(&key) {
                    Ok(k) if w.contacts.touching(k) => w.contacts.out[k].fn_mag,
                    _ => 0.0,
                }
            }
            Probe::ContactOverlap { a, b: bb } => {
                if a >= sp.len() || bb >= sp.len() {
                    return f64::NAN;
                }
                sp.radius[a] + sp.radius[bb] - (sp.pos[bb] - sp.pos[a]).norm()
            }
            Probe::WallForce { wall, axis } => w
                .walls
                .get(wall)
                .map_or(f64::NAN, |x| x.force[axis.index()]),
            Probe::WallLoad { wall, axis } => {
                let weight: f64 = b.mass.iter().sum::<f64>() * w.params.gravity.norm();
                w.walls
                    .get(wall)
                    .map_or(f64::NAN, |x| x.force[axis.index()] / weight)
            }
            Probe::Disp { body, axis } => {
                if body >= b.len() {
                    return f64::NAN;
                }
                (b.pos[body] - b.pos0[body])[axis.index()]
            }
            Probe::Vel { body, axis } => get(&b.vel, body, axis),
            Probe::Omega { body, axis } => get(&b.omega, body, axis),
            Probe::VelSync { body, axis } => sync.map_or(f64::NAN, |s| get(&s.0, body, axis)),
            Probe::OmegaSync { body, axis } => sync.map_or(f64::NAN, |s| get(&s.1, body, axis)),
            Probe::Rot { body, comp } => {
                let (Some(q), Some(q0)) = (b.ori.get(body), self.q0.get(body)) else {
                    return f64::NAN;
                };
                let mut d = (q * q0.inverse()).into_inner();
                if d.w < 0.0 {
                    d = -d;
                }
                match comp {
                    QComp::W => d.w,
                    QComp::X => d.i,
                    QComp::Y => d.j,
                    QComp::Z => d.k,
                }
            }
            Probe::BodyForce { body, axis } => get(&b.force, body, axis),
            Probe::BodyTorque { body, axis } => get(&b.torque, body, axis),
            Probe::Contacts => w
                .contacts
                .pairs
                .iter()
                .zip(w.contacts.gates())
                .filter(|((i, j), g)| g.active && sp.body[*i as usize] != sp.body[*j as usize])
                .count() as f64,
            Probe::Coordination => w.coordination(),
            Probe::SolidFraction { lo, hi } => solid_fraction(&sp.pos, &sp.radius, lo, hi),
            Probe::UnionFraction(l) => union_fraction(&sp.pos, &sp.radius, l.lo, l.hi, l.n),
        }
    }
}

/// Velocities and angular velocities synchronised with the positions of the current step,
/// `½(v(n−½) + v(n+½))`, from a copy of the integrator's update (the world is not changed).
pub fn sync_velocities(w: &World) -> (Vec<Vec3>, Vec<Vec3>) {
    let b = &w.state.bodies;
    (0..b.len())
        .map(|k| {
            let (_, v, om) = w.trial_advance(k);
            ((b.vel[k] + v) * 0.5, (b.omega[k] + om) * 0.5)
        })
        .unzip()
}

/// Volume of the ball `(c, r)` between the planes `z = z0` and `z = z1`:
/// `π ∫ (r² − (z − c_z)²) dz` over the clipped interval.
pub fn ball_slab_volume(cz: f64, r: f64, z0: f64, z1: f64) -> f64 {
    let a = (z0 - cz).max(-r);
    let b = (z1 - cz).min(r);
    if b <= a {
        return 0.0;
    }
    std::f64::consts::PI * (r * r * (b - a) - (b * b * b - a * a * a) / 3.0)
}

/// Solid fraction of the box `[lo, hi]`: spheres whose centre lies inside the box in `x` and `y`
/// count with their exact volume between `lo.z` and `hi.z`. (Meant for a box spanning the whole
/// cross-section of a container, where the `x`, `y` cut is by the walls themselves.)
pub fn solid_fraction(pos: &[Vec3], radius: &[f64], lo: [f64; 3], hi: [f64; 3]) -> f64 {
    let vol: f64 = pos
        .iter()
        .zip(radius)
        .filter(|(p, _)| p.x >= lo[0] && p.x <= hi[0] && p.y >= lo[1] && p.y <= hi[1])
        .map(|(p, &r)| ball_slab_volume(p.z, r, lo[2], hi[2]))
        .sum();
    vol / ((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]))
}

/// Fraction of the lattice points `lo + (i + ½)·h`, `h = (hi − lo)/n`, `i < n` per axis, that lie
/// strictly inside at least one sphere: the solid fraction of the union of the spheres in the box,
/// every overlap (clump members, contacts) counted once. The YADE script evaluates the same points
/// with the same arithmetic. Sampling error for a random configuration: the union's surface
/// crossing cells, `O(h/r)` per sphere and averaging out over many spheres (see the test).
pub fn union_fraction(
    pos: &[Vec3],
    radius: &[f64],
    lo: [f64; 3],
    hi: [f64; 3],
    n: [usize; 3],
) -> f64 {
    if n.contains(&0) {
        return f64::NAN;
    }
    let h = [0, 1, 2].map(|k| (hi[k] - lo[k]) / n[k] as f64);
    let coord = |k: usize, i: usize| lo[k] + (i as f64 + 0.5) * h[k];
    let mut inside = vec![false; n[0] * n[1] * n[2]];
    for (c, &r) in pos.iter().zip(radius) {
        // Index range of the points within r of the centre along each axis, widened by one
        // (the test below decides).
        let mut range = [(0usize, 0usize); 3];
        let mut empty = false;
        for k in 0..3 {
            let a = ((c[k] - r - lo[k]) / h[k] - 0.5).ceil() - 1.0;
            let b = ((c[k] + r - lo[k]) / h[k] - 0.5).floor() + 1.0;
            let a = a.max(0.0);
            let b = b.min(n[k] as f64 - 1.0);
            if b < a {
                empty = true;
                break;
            }
            range[k] = (a as usize, b as usize);
        }
        if empty {
            continue;
        }
        let r2 = r * r;
        for i in range[0].0..=range[0].1 {
            let dx = coord(0, i) - c[0];
            for j in range[1].0..=range[1].1 {
                let dy = coord(1, j) - c[1];
                for l in range[2].0..=range[2].1 {
                    let dz = coord(2, l) - c[2];
                    if dx * dx + dy * dy + dz * dz < r2 {
                        inside[(i * n[1] + j) * n[2] + l] = true;
                    }
                }
            }
        }
    }
    inside.iter().filter(|&&b| b).count() as f64 / inside.len() as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slab_volume_of_whole_and_half_ball() {
        let v = 4.0 / 3.0 * std::f64::consts::PI;
        assert!((ball_slab_volume(0.0, 1.0, -5.0, 5.0) - v).abs() < 1e-14);
        assert!((ball_slab_volume(0.0, 1.0, 0.0, 5.0) - v / 2.0).abs() < 1e-14);
        assert_eq!(ball_slab_volume(0.0, 1.0, 2.0, 3.0), 0.0);
    }

    #[test]
    fn union_fraction_counts_overlaps_once() {
        // One ball r = 1 in the box [-1, 1]³ at 100³ points: π/6 to the lattice error (measured
        // 7.4e-4 relative at this spacing, h/r = 0.02).
        let (lo, hi, n) = ([-1.0; 3], [1.0; 3], [100; 3]);
        let one = union_fraction(&[Vec3::zeros()], &[1.0], lo, hi, n);
        assert!(
            (one / (std::f64::consts::PI / 6.0) - 1.0).abs() < 1e-3,
            "{one}"
        );
        // The same ball twice, and a ball inside it, add nothing; the box is never exceeded.
        let p = [Vec3::zeros(), Vec3::zeros(), Vec3::new(0.2, 0.0, 0.0)];
        assert_eq!(union_fraction(&p, &[1.0, 1.0, 0.5], lo, hi, n), one);
        assert_eq!(union_fraction(&[Vec3::zeros()], &[5.0], lo, hi, n), 1.0);
        assert_eq!(
            union_fraction(&[Vec3::new(3.0, 0.0, 0.0)], &[1.0], lo, hi, n),
            0.0
        );
    }

    #[test]
    fn probe_json_round_trip() {
        let p = Probe::WallForce {
            wall: 0,
            axis: Axis::Z,
        };
        let s = serde_json::to_string(&p).unwrap();
        assert_eq!(s, r#"{"kind":"wall_force","wall":0,"axis":"z"}"#);
        assert_eq!(serde_json::from_str::<Probe>(&s).unwrap(), p);
        // The walls of a wall_stress probe sit next to `kind`, as the YADE script reads them.
        let p = Probe::WallStress(WallSum {
            walls: vec![3, 4],
            axis: Axis::X,
            area: 0.5,
        });
        let s = serde_json::to_string(&p).unwrap();
        assert_eq!(
            s,
            r#"{"kind":"wall_stress","walls":[3,4],"axis":"x","area":0.5}"#
        );
        assert_eq!(serde_json::from_str::<Probe>(&s).unwrap(), p);
    }
}
