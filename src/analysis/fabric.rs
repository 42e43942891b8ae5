//! Contact network descriptors of a packing: strong contacts and their kinds, the fabric tensor
//! of contact normals and its anisotropy, and the orientation histogram behind a rose diagram.
//!
//! Contacts counted: touching sphere–sphere contacts between different bodies that are not the
//! bond-companion contact of two bonded fibre spheres (those are part of a fibre, not of the
//! granular network). Each sphere contact counts once, so two clumps touching at two member spheres
//! give two contacts (PFC's convention for clumps of pebbles).
//!
//! - **Strong contact**: normal force above the mean normal force of the counted contacts.
//! - **Kinds**: by the materials of the two spheres, named by the caller (e.g. S–S, S–R, R–R).
//! - **Fabric tensor** `φ = ⟨n ⊗ n⟩` over the counted contacts (trace 1); its deviator
//!   `d = 15/2·(φ − I/3)` (the second-order Fourier coefficient of the normal distribution) and
//!   the scalar anisotropy `a = √(3/2 · d:d)`, zero for an isotropic network; for the common
//!   axisymmetric case `a = |d₁ − d₃|` (15/2 of the principal-value gap).
//! - **Major direction**: the eigenvector of the largest eigenvalue of `φ`, reported by its angle
//!   from the vertical (`z`) in degrees (0 = vertical) and by the sign of its x component.
//! - **Rose**: the normals projected on the x–z plane (the shear plane of the box), orientation
//!   `θ = atan2(n_z, n_x)` folded into [0°, 180°), counted in bins of equal width.

use crate::engine::world::World;
use crate::engine::Vec3;
use nalgebra::Matrix3;

/// One counted contact: its unit normal, normal force and material pair (ascending).
#[derive(Debug, Clone, Copy)]
pub struct ContactSample {
    pub normal: Vec3,
    pub fn_mag: f64,
    pub materials: (u16, u16),
}

/// The counted contacts of `world` (see the module docs).
pub fn samples(world: &World) -> Vec<ContactSample> {
    let sp = &world.state.spheres;
    world
        .contacts
        .pairs
        .iter()
        .zip(&world.contacts.hist)
        .zip(&world.contacts.out)
        .zip(world.contacts.gates())
        .filter(|(_, g)| g.active && g.part.is_none())
        .map(|(((&(i, j), h), o), _)| {
            let (a, b) = (sp.material[i as usize], sp.material[j as usize]);
            ContactSample {
                normal: h.normal,
                fn_mag: o.fn_mag,
                materials: (a.min(b), a.max(b)),
            }
        })
        .collect()
}

/// Strong-contact statistics.
#[derive(Debug, Clone, PartialEq)]
pub struct Strong {
    pub contacts: usize,
    pub strong: usize,
    pub mean_fn: f64,
    /// Per material pair `(a, b)`: share of the strong contacts (sums to 1 when any).
    pub shares: Vec<((u16, u16), f64)>,
}

/// Strong contacts and the share of each material pair among them; `pairs` lists the pairs to
/// report (in that order), so absent kinds appear with share 0.
pub fn strong(samples: &[ContactSample], pairs: &[(u16, u16)]) -> Strong {
    let n = samples.len();
    let mean = if n > 0 {
        samples.iter().map(|s| s.fn_mag).sum::<f64>() / n as f64
    } else {
        f64::NAN
    };
    let strong: Vec<&ContactSample> = samples.iter().filter(|s| s.fn_mag > mean).collect();
    let shares = pairs
        .iter()
        .map(|&(a, b)| {
            let key = (a.min(b), a.max(b));
            let c = strong.iter().filter(|s| s.materials == key).count();
            (
                key,
                if strong.is_empty() {
                    f64::NAN
                } else {
                    c as f64 / strong.len() as f64
                },
            )
        })
        .collect();
    Strong {
        contacts: n,
        strong: strong.len(),
        mean_fn: mean,
        shares,
    }
}

/// Fabric of contact normals.
#[derive(Debug, Clone, PartialEq)]
pub struct Fabric {
    pub tensor: Matrix3<f64>,
    /// `a = √(3/2 · d:d)`, `d = 15/2 (φ − I/3)`.
    pub anisotropy: f64,
    /// Angle of the major principal direction from the vertical, degrees, signed by its x
    /// component after orienting it upwards (positive: leaning towards +x).
    pub major_inclination_deg: f64,
}

/// Fabric tensor and anisotropy of the normals; NaN entries when there is no contact.
pub fn fabric(samples: &[ContactSample]) -> Fabric {
    if samples.is_empty() {
        return Fabric {
            tensor: Matrix3::from_element(f64::NAN),
            anisotropy: f64::NAN,
            major_inclination_deg: f64::NAN,
        };
    }
    let mut phi = Matrix3::zeros();
    for s in samples {
        phi += s.normal * s.normal.transpose();
    }
    phi /= samples.len() as f64;
    let d = (phi - Matrix3::identity() / 3.0) * 7.5;
    let a = (1.5 * d.component_mul(&d).sum()).sqrt();
    let eig = phi.symmetric_eigen();
    let (k, _) =
        eig.eigenvalues
            .iter()
            .enumerate()
            .fold((0, f64::NEG_INFINITY), |(bk, bv), (k, &v)| {
                if v > bv {
                    (k, v)
                } else {
                    (bk, bv)
                }
            });
    let mut e = eig.eigenvectors.column(k).into_owned();
    if e.z < 0.0 {
        e = -e;
    }
    let incl = e.z.clamp(-1.0, 1.0).acos().to_degrees() * if e.x < 0.0 { -1.0 } else { 1.0 };
    Fabric {
        tensor: phi,
        anisotropy: a,
        major_inclination_deg: incl,
    }
}

/// Rose histogram: counts of the x–z orientation `θ ∈ [0°, 180°)` in `bins` equal bins (normals
/// lying along `y` have no x–z orientation and are left out).
pub fn rose(samples: &[ContactSample], bins: usize) -> Vec<usize> {
    let mut h = vec![0usize; bins.max(1)];
    for s in samples {
        let (x, z) = (s.normal.x, s.normal.z);
        if x * x + z * z < 1e-12 {
            continue;
        }
        let mut th = z.atan2(x).to_degrees();
        if th < 0.0 {
            th += 180.0;
        }
        if th >= 180.0 {
            th -= 180.0;
        }
        let nb = h.len();
        let k = ((th / 180.0) * nb as f64) as usize;
        h[k.min(nb - 1)] += 1;
    }
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(n: Vec3, f: f64) -> ContactSample {
        ContactSample {
            normal: n.normalize(),
            fn_mag: f,
            materials: (0, 0),
        }
    }

    #[test]
    fn isotropic_normals_have_zero_anisotropy() {
        // The six axis directions: φ = I/3 exactly.
        let s: Vec<_> = [Vec3::x(), Vec3::y(), Vec3::z()]
            .iter()
            .flat_map(|&n| [sample(n, 1.0), sample(-n, 1.0)])
            .collect();
        let f = fabric(&s);
        assert!(f.anisotropy.abs() < 1e-12, "{}", f.anisotropy);
    }

    #[test]
    fn all_vertical_normals() {
        // φ = diag(0, 0, 1): d = 15/2·diag(−1/3, −1/3, 2/3), a = √(3/2·(56.25·6/9)) = 7.5.
        let s = vec![sample(Vec3::z(), 1.0); 4];
        let f = fabric(&s);
        assert!((f.anisotropy - 7.5).abs() < 1e-12);
        assert!(f.major_inclination_deg.abs() < 1e-9);
        let r = rose(&s, 18);
        assert_eq!(r[9], 4);
    }

    #[test]
    fn strong_shares() {
        let mut s = vec![sample(Vec3::z(), 1.0), sample(Vec3::z(), 3.0)];
        s[1].materials = (0, 1);
        let st = strong(&s, &[(0, 0), (0, 1), (1, 1)]);
        assert_eq!(st.strong, 1);
        assert_eq!(st.shares[1].1, 1.0);
        assert_eq!(st.shares[0].1, 0.0);
    }
}
