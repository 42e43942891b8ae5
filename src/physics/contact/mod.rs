//! Contact between two spheres of different bodies, or a sphere and a wall.
//!
//! Conventions: the unit normal `n` points from sphere 1 to sphere 2 (or from the sphere to the
//! wall); `overlap δ = r1 + r2 − |x2 − x1|`; the force returned acts on sphere 1, the opposite on
//! sphere 2. Contact point `c = x1 + (r1 − δ/2)·n` (YADE's ScGeom).

pub mod cohesion_constant;
pub mod damping_viscous;
pub mod normal_hertz;
pub mod normal_linear;
pub mod rolling_rrlinear;
pub mod tangential_coulomb;

use crate::engine::Vec3;
use serde::{Deserialize, Serialize};

pub use cohesion_constant::Cohesion;
pub use damping_viscous::Damping;
pub use normal_linear::StiffnessRule;
pub use rolling_rrlinear::Rolling;

/// Normal slot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Normal {
    /// `kn` from a modulus `E*` by a stiffness rule (see [`normal_linear`]).
    Linear {
        #[serde(deserialize_with = "crate::units::with::pressure")]
        e_star: f64,
        #[serde(default)]
        rule: StiffnessRule,
    },
    /// A prescribed constant `kn` in N/m (LIGGGHTS `hooke/stiffness`).
    LinearFixed {
        #[serde(deserialize_with = "crate::units::with::stiffness")]
        kn: f64,
    },
    /// Hertz–Mindlin (see [`normal_hertz`]): `Fn = 4/3·E*·√R*·δ^(3/2)`, `ks = kn·2(1−ν)/(2−ν)`.
    Hertz {
        #[serde(deserialize_with = "crate::units::with::pressure")]
        e_star: f64,
        poisson: f64,
    },
}

/// Tangential slot.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(tag = "model", rename_all = "snake_case", deny_unknown_fields)]
pub enum Tangential {
    /// Incremental linear shear spring `ks = kn/κ` capped by Coulomb friction `μ·Fn`.
    Coulomb { kappa: f64, mu: f64 },
}

/// The contact law of one pair of materials.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PairLaw {
    pub normal: Normal,
    pub tangential: Tangential,
    /// Rolling resistance; `None` (the paper's main model) for `M_c = 0`.
    pub rolling: Option<Rolling>,
    /// Viscous contact damping (see [`damping_viscous`]); `None` in the paper's model.
    pub damping: Option<Damping>,
    /// Cohesion (see [`cohesion_constant`]); `None` in the paper's model.
    pub cohesion: Option<Cohesion>,
}

/// Parameters of one contact, fixed when it forms.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ContactParams {
    pub kn: f64,
    pub ks: f64,
    pub mu: f64,
}

/// State carried by a contact from step to step: what the kernels read and write for a pair
/// that touches, one cache line of 64 B.
///
/// Whether the pair touches and, for two spheres of a fibre, its bond are kept apart in the
/// pair's [`crate::engine::contacts::Gate`] (read for every candidate, touching or not); the
/// rolling moment, used only by a law with rolling resistance, in an array of its own
/// ([`crate::engine::contacts::PairList::rolling`]); the friction coefficient is the law's
/// (it is the same for every contact of a pair of materials, and a new material table gives
/// it to the existing contacts too, see [`crate::engine::World::set_materials`]).
///
/// Why one line: on the settled packing of bench scenario A the touching pairs are most of the
/// kernel's cost, and perf saw the prefetches of a touching pair's history and output slot
/// stall. The history was 120 B (with the flag, the bond, the friction coefficient and the
/// rolling moment), 2–3 cache lines per touching pair; it is now one, aligned to the line, and
/// nothing of a pair's state is kept twice. Measured against the 120 B layout (`bench
/// --scenario A --ours-only --threads 1,2 --repeat 5 --baseline`, side by side): kernel floor
/// 1.050 (1 thread) and 1.025 (2 threads), full step 0.983 and 0.976 (medians; the host's
/// noise is ±10 %), so the stall was not what limits the step; memory 2,421 → 2,152 B per
/// sphere, the traffic model 1,423 → 1,258 B per sphere-step. Results unchanged bit for bit.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[repr(C, align(64))]
pub struct History {
    /// Elastic shear force (acting on sphere 2 with the YADE sign: the force on sphere 1 is `−shear`).
    pub shear: Vec3,
    /// Normal at the previous step, to rotate `shear` (and the rolling moment) into the new
    /// tangent plane.
    pub normal: Vec3,
    /// Normal stiffness, fixed when the contact forms (for Hertz, the tangent stiffness of
    /// this step).
    pub kn: f64,
    /// Shear stiffness, as `kn`.
    pub ks: f64,
}

const _: () = assert!(std::mem::size_of::<History>() == 64);

/// What a contact law updates in place for one contact: its [`History`] and its rolling
/// moment (acting on sphere 2), which are kept in separate arrays.
pub struct Springs<'a> {
    pub hist: &'a mut History,
    pub rolling: &'a mut Vec3,
}

impl PairLaw {
    /// A linear normal spring and Coulomb friction, with no rolling resistance, dashpot or
    /// cohesion: the paper's law, for which the kernels run [`update_for`] without the others'
    /// branches.
    pub fn is_plain(&self) -> bool {
        !matches!(self.normal, Normal::Hertz { .. })
            && self.rolling.is_none()
            && self.damping.is_none()
            && self.cohesion.is_none()
    }

    /// Parameters for a new contact between radii `r1`, `r2` (`r2 = None` for a wall).
    pub fn birth(&self, r1: f64, r2: Option<f64>) -> ContactParams {
        let kn = match self.normal {
            Normal::Linear { e_star, rule } => normal_linear::stiffness(rule, e_star, r1, r2),
            Normal::LinearFixed { kn } => kn,
            // The tangent stiffness vanishes at first touch; it is recomputed every step.
            Normal::Hertz { .. } => 0.0,
        };
        let (ks, mu) = match self.tangential {
            Tangential::Coulomb { kappa, mu } => (kn / kappa, mu),
        };
        ContactParams { kn, ks, mu }
    }

    /// The largest normal stiffness this law gives for spheres of radius up to `r_max`
    /// (used to derive the critical time step).
    pub fn max_stiffness(&self, r_min: f64, r_max: f64) -> f64 {
        let cand = [
            self.dt_stiffness(r_max, Some(r_max)),
            self.dt_stiffness(r_max, Some(r_min)),
            self.dt_stiffness(r_max, None),
            self.dt_stiffness(r_min, None),
        ];
        cand.into_iter().fold(0.0, f64::max)
    }

    /// The normal stiffness that sets the time step for radii `r1`, `r2`: the linear `kn`; for
    /// Hertz the tangent stiffness at an overlap of [`normal_hertz::DT_OVERLAP`]`·R*`; with
    /// viscous damping divided by [`damping_viscous::dt_factor`]`²` (a damped oscillator needs a
    /// shorter leapfrog step).
    pub fn dt_stiffness(&self, r1: f64, r2: Option<f64>) -> f64 {
        let k = match self.normal {
            Normal::Hertz { e_star, .. } => {
                let rs = normal_hertz::effective_radius(r1, r2);
                normal_hertz::stiffness(e_star, rs, normal_hertz::DT_OVERLAP * rs)
            }
            _ => self.birth(r1, r2).kn,
        };
        match self.damping {
            Some(Damping::Viscous { ratio }) => k / damping_viscous::dt_factor(ratio).powi(2),
            None => k,
        }
    }
}

/// Kinematics of a contact at this step.
#[derive(Debug, Clone, Copy)]
pub struct Geometry {
    pub normal: Vec3,
    pub overlap: f64,
    /// Relative velocity of body 2 with respect to body 1 at the contact point.
    pub rel_vel: Vec3,
    /// Sum of the two angular velocities (for the twist part of the spring rotation).
    pub omega_sum: Vec3,
    /// Angular velocity of body 2 relative to body 1 (rolling resistance).
    pub rel_omega: Vec3,
    /// The normal spring may pull (the bilateral linear part inside a fibre); otherwise no tension.
    pub tension: bool,
    /// Reduced mass of the two bodies (the body's mass against a wall); used by viscous damping.
    pub mass: f64,
}

/// What a contact exerts this step.
#[derive(Debug, Clone, Copy, Default)]
pub struct ContactForce {
    /// Total force on sphere 1 (normal + shear).
    pub force: Vec3,
    /// Normal force, compression positive (negative only for a bilateral linear part in a fibre).
    pub fn_mag: f64,
    /// Elastic energy stored in the contact springs.
    pub energy: f64,
    /// Couple on sphere 1 besides the moment of `force` (rolling resistance; sphere 2 gets the
    /// opposite).
    pub moment: Vec3,
}

/// Updates a contact's history and rolling moment (`springs`; the rolling moment is zeroed when
/// the contact forms, otherwise left alone unless the law has rolling resistance) and returns
/// the contact's force. `fresh` is true when the pair did not touch at the last step: the
/// contact forms, with the law's stiffnesses. Call only while `g.overlap > 0`.
///
/// Order of operations as in YADE's `Law2_ScGeom_FrictPhys_CundallStrack`: the shear force is
/// first rotated with the contact (the small-rotation update of ScGeom, `Fs −= Fs × (n_old × n)`,
/// then `Fs −= Fs × (½dt (ω1+ω2)·n) n`), then incremented by `−ks·v_t·dt`, then capped.
///
/// Always inlined: called out of line, the `Geometry` the kernel has just built goes through the
/// stack and is reloaded (perf's top sample of the kernel sat on those reloads). Inlined, the
/// kernel on the sphere packing was 1.02–1.59× the out-of-line one (medians of five side-by-side
/// runs on a noisy host), never slower; the arithmetic is the same.
///
/// `PLAIN = false` runs any law. `PLAIN = true` is for plain laws only ([`PairLaw::is_plain`]):
/// the same operations on the same values without the other terms' branches, so the same bits
/// (a unit test pins it). The kernels run it when every law of the material table is plain: the
/// code of the touching pair is then shorter and keeps more of its values in registers. Measured
/// side by side (`bench --scenario A,D --ours-only --threads 1,2 --repeat 5 --baseline`): kernel
/// floor 1.084 and 1.057 × on A (1, 2 threads), 1.087 and 1.061 × on D, faster in 18 of the 20
/// repetitions; the full steps 0.99–1.07 ×, within the host's noise.
///
/// The plain case is written a second time, four contacts in AVX lanes, in
/// `engine::lanes::law4`: a change of it here must be made there too (the unit test there
/// compares the two bit for bit, and fails otherwise).
#[inline(always)]
pub fn update_for<const PLAIN: bool>(
    law: &PairLaw,
    fresh: bool,
    springs: Springs,
    g: &Geometry,
    dt: f64,
    r1: f64,
    r2: Option<f64>,
) -> ContactForce {
    debug_assert!(!PLAIN || law.is_plain());
    let Springs { hist: h, rolling } = springs;
    let Tangential::Coulomb { mu, .. } = law.tangential;
    if fresh {
        let p = law.birth(r1, r2);
        (h.kn, h.ks) = (p.kn, p.ks);
        h.shear = Vec3::zeros();
        *rolling = Vec3::zeros();
    } else {
        let orth = h.normal.cross(&g.normal);
        let twist = h.normal * (dt * 0.5 * h.normal.dot(&g.omega_sum));
        h.shear -= h.shear.cross(&orth);
        h.shear -= h.shear.cross(&twist);
        if !PLAIN && law.rolling.is_some() {
            *rolling -= rolling.cross(&orth);
            *rolling -= rolling.cross(&twist);
        }
    }
    h.normal = g.normal;
    let mut fn_signed = match law.normal {
        Normal::Hertz { e_star, poisson } if !PLAIN => {
            let rs = normal_hertz::effective_radius(r1, r2);
            h.kn = normal_hertz::stiffness(e_star, rs, g.overlap);
            h.ks = h.kn * normal_hertz::shear_ratio(poisson);
            normal_hertz::force(e_star, rs, g.overlap)
        }
        _ if g.tension => h.kn * g.overlap,
        _ => normal_linear::force(h.kn, g.overlap),
    };
    let fn_mag = fn_signed.abs();
    let vt = g.rel_vel - g.normal * g.normal.dot(&g.rel_vel);
    tangential_coulomb::update(&mut h.shear, &vt, h.ks, mu, fn_mag, dt);
    let elastic_normal = match law.normal {
        Normal::Hertz { .. } if !PLAIN => 0.4 * fn_signed * g.overlap,
        _ => 0.5 * fn_signed * g.overlap,
    };
    let mut energy = elastic_normal
        + if h.ks > 0.0 {
            0.5 * h.shear.norm_squared() / h.ks
        } else {
            0.0
        };
    // Dashpots and cohesion act on the force only; the springs' history is unchanged.
    let mut shear_total = h.shear;
    if let (false, Some(Damping::Viscous { ratio })) = (PLAIN, law.damping) {
        let vn = g.normal.dot(&g.rel_vel);
        fn_signed -= damping_viscous::coefficient(ratio, g.mass, h.kn) * vn;
        if h.shear.norm() < mu * fn_mag {
            // `shear` acts on body 2: its dashpot opposes body 2's tangential velocity.
            shear_total -= vt * damping_viscous::coefficient(ratio, g.mass, h.ks);
        }
    }
    if let (false, Some(Cohesion::Constant { stress })) = (PLAIN, law.cohesion) {
        fn_signed -= cohesion_constant::pull_off(stress, r1, r2);
    }
    let mut moment = Vec3::zeros();
    if let (false, Some(Rolling::Rrlinear { mu_r })) = (PLAIN, law.rolling) {
        let rbar = rolling_rrlinear::effective_radius(r1, r2);
        energy += rolling_rrlinear::update(
            rolling,
            &g.rel_omega,
            &g.normal,
            rolling_rrlinear::stiffness(h.ks, rbar),
            rolling_rrlinear::limit(mu_r, rbar, fn_signed),
            dt,
        );
        moment = -*rolling;
    }
    ContactForce {
        force: -(g.normal * fn_signed + shear_total),
        fn_mag: fn_signed,
        energy,
        moment,
    }
}

/// A plain law for the tests (E* = 300 MPa by the PFC rule, κ = 1.5, μ = 0.5).
#[cfg(test)]
pub(crate) fn plain_law() -> PairLaw {
    PairLaw {
        normal: Normal::Linear {
            e_star: 3e8,
            rule: StiffnessRule::Pfc,
        },
        tangential: Tangential::Coulomb {
            kappa: 1.5,
            mu: 0.5,
        },
        rolling: None,
        damping: None,
        cohesion: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn bits(v: &Vec3) -> [u64; 3] {
        [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()]
    }

    /// The kernels' path for the paper's law gives the general path's bits: random contacts,
    /// fresh and carried, sliding and sticking, with and without tension.
    #[test]
    fn the_plain_path_is_the_general_one_bit_for_bit() {
        let law = plain_law();
        assert!(law.is_plain());
        let mut rng = rand_pcg::Pcg64::seed_from_u64(11);
        let mut v = |s: f64| {
            Vec3::new(
                rng.gen_range(-s..s),
                rng.gen_range(-s..s),
                rng.gen_range(-s..s),
            )
        };
        for k in 0..2_000 {
            let h0 = History {
                shear: v(1e-2),
                normal: v(1.0).normalize(),
                kn: 2e5,
                ks: 2e5 / 1.5,
            };
            let g = Geometry {
                normal: (h0.normal + v(1e-3)).normalize(),
                // Negative only where the spring may pull (inside a fibre).
                overlap: if k % 7 == 0 {
                    v(1e-6).x
                } else {
                    v(1e-6).x.abs()
                },
                rel_vel: v(1e-2),
                omega_sum: v(10.0),
                rel_omega: v(10.0),
                tension: k % 7 == 0,
                mass: 0.0,
            };
            let (mut h1, mut h2) = (h0, h0);
            let r0 = v(1e-9);
            let (mut r1, mut r2) = (r0, r0);
            let fresh = k % 5 == 0;
            let a = update_for::<true>(
                &law,
                fresh,
                Springs {
                    hist: &mut h1,
                    rolling: &mut r1,
                },
                &g,
                1e-7,
                4e-4,
                Some(5e-4),
            );
            let b = update_for::<false>(
                &law,
                fresh,
                Springs {
                    hist: &mut h2,
                    rolling: &mut r2,
                },
                &g,
                1e-7,
                4e-4,
                Some(5e-4),
            );
            assert_eq!(bits(&a.force), bits(&b.force), "force, case {k}");
            assert_eq!(bits(&a.moment), bits(&b.moment), "moment, case {k}");
            assert_eq!(
                a.fn_mag.to_bits(),
                b.fn_mag.to_bits(),
                "normal force, case {k}"
            );
            assert_eq!(a.energy.to_bits(), b.energy.to_bits(), "energy, case {k}");
            assert_eq!(bits(&h1.shear), bits(&h2.shear), "shear spring, case {k}");
            assert_eq!(bits(&h1.normal), bits(&h2.normal), "normal, case {k}");
            assert_eq!(
                (h1.kn.to_bits(), h1.ks.to_bits()),
                (h2.kn.to_bits(), h2.ks.to_bits())
            );
            assert_eq!(bits(&r1), bits(&r2), "rolling moment, case {k}");
        }
    }

    /// Each of the other laws' terms takes a law off the plain path.
    #[test]
    fn any_other_term_is_not_plain() {
        let mut l = plain_law();
        l.normal = Normal::LinearFixed { kn: 1e4 };
        assert!(l.is_plain());
        l.normal = Normal::Hertz {
            e_star: 3e8,
            poisson: 0.3,
        };
        assert!(!l.is_plain());
        let mut l = plain_law();
        l.rolling = Some(Rolling::Rrlinear { mu_r: 0.05 });
        assert!(!l.is_plain());
        let mut l = plain_law();
        l.damping = Some(Damping::Viscous { ratio: 0.1 });
        assert!(!l.is_plain());
        let mut l = plain_law();
        l.cohesion = Some(Cohesion::Constant { stress: 1e3 });
        assert!(!l.is_plain());
    }
}
