//! Fibre descriptors of the paper (§4.2.3–4.2.4), with the two the paper leaves undefined made
//! precise here.
//!
//! - **Length ratio** `l/l0`: `l` is the length along the chain of sphere centres
//!   `Σ |x_{k+1} − x_k|`, `l0` the same when the fibre was made. Averaged over fibres.
//! - **Bending angles** `α_k`, `k = 1…n−2`: the angle at centre `x_k` between `x_{k−1}` and
//!   `x_{k+1}`, in degrees (180° = straight). A fibre's `ᾱ` is the mean of its `n − 2` angles; the
//!   reported value is the mean over fibres.
//! - **Internal axial force** of a bond: `N = F̄n − F_lin`, the bond's normal force (tension
//!   positive) minus the normal force of the linear contact between the same two spheres
//!   (compression positive; zero when that part is off or not loaded).
//! - **`A_T`, normalised average tensile force**: `A_T = ⟨max(N, 0)⟩_bonds / ⟨f_n⟩_contacts`, the
//!   mean over all bonds of the tensile part of `N` divided by the mean normal force of all
//!   touching contacts between spheres that are not bonded to each other. Dimensionless: the
//!   fibres' tension in units of the typical contact force of the packing. NaN when there is no
//!   such contact (a lone fibre).
//! - **`R_TC`, ratio of tensile to compressive force**: `Σ max(N, 0) / Σ max(−N, 0)` over all
//!   bonds; > 1 when tension dominates. +∞ when no bond is compressed, NaN when all `N = 0`.

use crate::engine::world::World;
use crate::engine::Vec3;

/// Angle at `b` between `a` and `c`, in degrees (180 = straight).
pub fn angle_deg(a: &Vec3, b: &Vec3, c: &Vec3) -> f64 {
    let u = a - b;
    let v = c - b;
    let cos = (u.dot(&v) / (u.norm() * v.norm())).clamp(-1.0, 1.0);
    cos.acos().to_degrees()
}

/// The `n − 2` local bending angles of a chain of centres.
pub fn bending_angles(points: &[Vec3]) -> Vec<f64> {
    points
        .windows(3)
        .map(|w| angle_deg(&w[0], &w[1], &w[2]))
        .collect()
}

/// Length along the chain of centres.
pub fn chain_length(points: &[Vec3]) -> f64 {
    points.windows(2).map(|w| (w[1] - w[0]).norm()).sum()
}

/// Descriptors of one fibre.
#[derive(Debug, Clone, PartialEq)]
pub struct FibreState {
    pub length_ratio: f64,
    pub mean_bending_angle: f64,
    /// Internal axial force `N` of each bond (tension positive), N.
    pub axial_forces: Vec<f64>,
    /// Bending angle at each sphere (180 at the two ends, which have none).
    pub vertex_angles: Vec<f64>,
}

/// Averages over all fibres.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Descriptors {
    pub length_ratio: f64,
    pub mean_bending_angle: f64,
    pub a_t: f64,
    pub r_tc: f64,
}

/// Per-fibre state.
pub fn fibre_states(world: &World) -> Vec<FibreState> {
    let pos = &world.state.spheres.pos;
    world
        .fibres
        .iter()
        .map(|f| {
            let (a, n) = (f.first_sphere as usize, f.spheres as usize);
            let pts = &pos[a..a + n];
            let angles = bending_angles(pts);
            let mean = if angles.is_empty() {
                180.0
            } else {
                angles.iter().sum::<f64>() / angles.len() as f64
            };
            let mut vertex = vec![180.0; n];
            vertex[1..n - 1].copy_from_slice(&angles);
            let axial = (0..n - 1)
                .map(|k| axial_force(world, f.first_bond as usize + k))
                .collect();
            FibreState {
                length_ratio: chain_length(pts) / f.rest_length,
                mean_bending_angle: mean,
                axial_forces: axial,
                vertex_angles: vertex,
            }
        })
        .collect()
}

/// `N` of bond `b`: bond normal force minus the linear contact's compression between the pair.
pub fn axial_force(world: &World, b: usize) -> f64 {
    let bonds = &world.bonds;
    let f_bond = if bonds.state[b].intact {
        bonds.state[b].f_n
    } else {
        0.0
    };
    let lin = world
        .contacts
        .pairs
        .binary_search(&bonds.pairs[b])
        .ok()
        .filter(|&k| world.contacts.touching(k))
        .map(|k| world.contacts.out[k].fn_mag)
        .unwrap_or(0.0);
    f_bond - lin
}

/// Averages over fibres, `A_T` and `R_TC` as defined in the module documentation.
pub fn descriptors(world: &World) -> Descriptors {
    let states = fibre_states(world);
    if states.is_empty() {
        return Descriptors {
            length_ratio: f64::NAN,
            mean_bending_angle: f64::NAN,
            a_t: f64::NAN,
            r_tc: f64::NAN,
        };
    }
    let nf = states.len() as f64;
    let lr = states.iter().map(|s| s.length_ratio).sum::<f64>() / nf;
    let ab = states.iter().map(|s| s.mean_bending_angle).sum::<f64>() / nf;
    let (mut t, mut c, mut nb) = (0.0, 0.0, 0usize);
    for s in &states {
        for &n in &s.axial_forces {
            t += n.max(0.0);
            c += (-n).max(0.0);
            nb += 1;
        }
    }
    let (mut fsum, mut fcount) = (0.0, 0usize);
    for (g, o) in world.contacts.gates().iter().zip(&world.contacts.out) {
        if g.active && g.part.is_none() {
            fsum += o.fn_mag;
            fcount += 1;
        }
    }
    let mean_contact = if fcount > 0 {
        fsum / fcount as f64
    } else {
        f64::NAN
    };
    let a_t = (t / nb.max(1) as f64) / mean_contact;
    let r_tc = if c > 0.0 {
        t / c
    } else if t > 0.0 {
        f64::INFINITY
    } else {
        f64::NAN
    };
    Descriptors {
        length_ratio: lr,
        mean_bending_angle: ab,
        a_t,
        r_tc,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn straight_chain_is_180_degrees() {
        let pts: Vec<Vec3> = (0..7)
            .map(|k| Vec3::new(0.5e-3 * k as f64, 0.0, 0.0))
            .collect();
        for a in bending_angles(&pts) {
            assert!((a - 180.0).abs() < 1e-9);
        }
        assert!((chain_length(&pts) - 3e-3).abs() < 1e-15);
    }

    #[test]
    fn chain_bent_by_a_known_angle() {
        // A kink of 30° at the middle sphere: the local angle there is 150°, the others 180°.
        let d = 0.5e-3;
        let mut pts: Vec<Vec3> = (0..4).map(|k| Vec3::new(d * k as f64, 0.0, 0.0)).collect();
        let th = 30f64.to_radians();
        for k in 1..4 {
            pts.push(pts[3] + Vec3::new(th.cos(), th.sin(), 0.0) * (d * k as f64));
        }
        let a = bending_angles(&pts);
        assert_eq!(a.len(), 5);
        assert!((a[2] - 150.0).abs() < 1e-9, "{a:?}");
        for k in [0, 1, 3, 4] {
            assert!((a[k] - 180.0).abs() < 1e-9);
        }
        // ᾱ = (4·180 + 150)/5.
        let mean = a.iter().sum::<f64>() / 5.0;
        assert!((mean - 174.0).abs() < 1e-9);
    }
}
