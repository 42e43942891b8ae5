//! Mass properties of a rigid clump of overlapping spheres (a sand grain made of ~25 spheres).
//!
//! SI units throughout: metres, kilograms, kg/m³, kg·m².
//!
//! Two rules, chosen by [`InertiaRule`]:
//!
//! # `InertiaRule::Union`: the union of the spheres, each overlap counted once
//!
//! **Ownership.** Member `k` (centre `c_k`, radius `R_k`) owns the points of its ball that lie in
//! no *earlier* member `j < k`, so every point of the union is owned by exactly one member and
//!
//! ```text
//! V = Σ_k ∫_{Ω_k} dV,   first moment F = Σ_k ∫_{Ω_k} x dV,   S = Σ_k ∫_{Ω_k} x xᵀ dV,
//! Ω_k = B_k \ ∪_{j<k} B_j .
//! ```
//!
//! Members contained in another member (`|c_i − c_j| + R_i ≤ R_j`; of identical members the first
//! is kept) add nothing to the union and are dropped first, so a sphere inside another (or a
//! repeated member) gives exactly the big sphere. A member that overlaps no earlier member owns its
//! whole ball, whose moments are closed form: `V = 4/3 π R³`, `F = 0`, `S = V R²/5 · 1` about its
//! centre (a single sphere is therefore exact).
//!
//! **Rays.** In spherical coordinates centred on `c_k`, `x = c_k + r u`, `dV = r² dr dΩ`. Along the
//! ray of direction `u`, `r ∈ [0, R_k]`, earlier sphere `j` covers the points with
//! `|c_k + r u − c_j|² < R_j²`, i.e. with `e = c_k − c_j`, `b = u·e`,
//!
//! ```text
//! r² + 2 b r + |e|² − R_j² < 0   ⇔   r ∈ (−b − √Δ, −b + √Δ),   Δ = b² − |e|² + R_j²  (if Δ > 0),
//! ```
//!
//! clipped to `[0, R_k]`. These intervals are sorted and subtracted from `[0, R_k]` (interval
//! arithmetic), and the radial moments are integrated *exactly* on what remains:
//! `q_m = Σ_intervals (b^{m+1} − a^{m+1})/(m+1)` for `m = 2, 3, 4`, giving the ray's contribution
//! `q₂` to the volume, `q₃ u` to the first moment and `q₄ u uᵀ` to the second moment about `c_k`.
//!
//! **Angles.** `∫ dΩ` uses Gauss–Legendre in `cos θ` with `n = angular_nodes` nodes times the
//! uniform trapezoid rule in `φ` with `2n` nodes (weights `w_i · π/n`, total 4π). This product rule
//! integrates polynomials of `u` of degree `< 2n` exactly (so whole balls come out exact for
//! `n ≥ 2`), but the ray integrand is only piecewise smooth: it has kinks on the circles where the
//! spheres' surfaces intersect and square-root edges where rays graze an earlier sphere inside
//! `B_k`. Convergence is therefore algebraic, not spectral. The polar axis of the grid is a fixed
//! generic direction ([`GRID_ROTATION`]) rather than `z`: clumps are often built with members
//! along a coordinate axis, and a kink circle that coincides with a ring of constant `cos θ` is the
//! worst case for the rule (the one-dimensional `O(n⁻²)` Gauss–Legendre error with no averaging).
//!
//! **Pairwise overlaps in closed form.** With the plain rule above, two half-overlapping spheres
//! (R = 1 mm, d = 1 mm) reach a relative mass error below 1e-6 in every orientation only from
//! n = 256 on, and the pair R = 1 / 0.6 mm, d = 1.1 mm not even at n = 384 (measured; observed
//! order ≈ 2–2.5 in n, with oscillating sign, see the convergence test), while n = 384 costs
//! ≈ 120 ms for a 25-sphere grain. So the removed part is split by inclusion–exclusion along
//! each ray: with `I_j` the interval covered by sphere `j`,
//!
//! ```text
//! m([0,R_k] \ ∪_j I_j) = m([0,R_k]) − Σ_j m(I_j) + (Σ_j m(I_j) − m(∪_j I_j)).
//! ```
//!
//! The angular integral of the first term is the whole ball and that of `m(I_j)` is the lens
//! `B_k ∩ B_j` (the ray sets `{r ∈ I_j}` sweep exactly `B_k ∩ B_j`, a line meeting a ball in one
//! interval), both closed form (lens: the slice integrals below, rotated onto the axis `c_j − c_k`:
//! `F = S_x ê`, `S = S_xx ê êᵀ + S_yy (1 − ê êᵀ)`). Only the last bracket, the part of the ray
//! covered by two or more earlier spheres, goes through the quadrature. The ownership, the rays and
//! the exact interval moments are those of the plain rule; the result is the same integral, but
//! a pair of spheres (or a chain in which no ray meets two earlier lenses) is now exact to
//! round-off at any `n`, and the quadrature error comes only from multiply covered regions.
//!
//! **Assembly.** Each member's moments are taken about its own centre and shifted to the centre of
//! mass with no large cancellation: with `V_k, F_k, S_k` about `c_k`,
//! `c = c_0 + Σ_k (V_k (c_k − c_0) + F_k) / V`, and with `a_k = c_k − c`
//!
//! ```text
//! S' = Σ_k [ S_k + a_k F_kᵀ + F_k a_kᵀ + V_k a_k a_kᵀ ]      (second moment about c)
//! I  = ρ ( tr(S') 1 − S' )                                    (inertia tensor about c)
//! ```
//!
//! **Default and accuracy** ([`DEFAULT_ANGULAR_NODES`] = 128; measured, relative errors):
//! - two spheres R = 1 mm, d = 1 mm, and R = 1 / 0.6 mm, d = 1.1 mm, along x, z and two generic
//!   axes: against [`two_sphere_union_exact`], mass ≤ 2e-15, both moments ≤ 2e-14, centre ≤ 6e-14 R,
//!   at n = 128 and n = 64 alike (closed-form lens: round-off, independent of n).
//!   The plain rule (no closed-form pairs) on the same pairs and axes, worst case:
//!   equal pair mass 2.9e-6 (n = 64) / 2.2e-6 (n = 128), moments 5.2e-6 / 3.8e-6;
//!   unequal pair mass 1.8e-5 / 1.2e-5, moments 2.1e-5 / 1.5e-5.
//! - three collinear spheres with a triple overlap (exact by slices), four axes: mass error
//!   ≤ 2.7e-5 at n = 64, ≤ 7.9e-6 at n = 128, ≤ 4.6e-7 at n = 256.
//! - random 25-sphere grains (union ≈ half the summed member volume), against n = 1536: mass
//!   1.7e-5–7.7e-5 and inertia 1.6e-5–6.1e-5 at n = 64; mass 0.9e-5–2.1e-5 and inertia
//!   0.5e-5–2.0e-5 at n = 128. Time per grain in release at n = 128: 14–20 ms on the idle
//!   2-core machine, 19 ms mean (27 ms worst) while other builds were running; n = 64 takes
//!   ≈ 5 ms. The cost grows as n² times the number of overlapping earlier members.
//!
//! # `InertiaRule::SumOfMembers`: YADE's rule with `discretization = 0`
//!
//! Every member counts with its full mass, overlaps twice: `m = Σ m_k`, `m_k = ρ 4/3 π R_k³`,
//! `c = Σ m_k c_k / m`, and with `a_k = c_k − c`
//! `I = Σ_k [ 2/5 m_k R_k² 1 + m_k (|a_k|² 1 − a_k a_kᵀ) ]`. The reported volume is `Σ 4/3 π R_k³`.
//! For two spheres R = 1 mm, d = 1 mm this is 32/27 of the union, +18.5 %.
//!
//! # Two spheres exactly: [`two_sphere_union_exact`]
//!
//! The union of two spheres is axisymmetric. Put `c_1` at `x = 0` and `c_2` at `x = d` on the axis.
//! The slice at `x` is a disc of radius² `max(ρ₁², ρ₂²)` with `ρ₁² = R₁² − x²` and
//! `ρ₂² = R₂² − (x − d)²`; since `ρ₁² − ρ₂² = R₁² − R₂² + d² − 2 d x`, sphere 1 gives the slice for
//! `x < h = (d² + R₁² − R₂²)/(2d)` (the plane of the intersection circle) and sphere 2 for `x > h`.
//! So the union is the slab of ball 1 over `[−R₁, min(h, R₁)]` plus the slab of ball 2 over
//! `[max(h, d − R₂), d + R₂]`. This also covers disjoint spheres (`h ≥ R₁`, `h ≤ d − R₂`) and one
//! sphere inside the other (one slab empty); `d = 0` gives the larger ball. For a slab of a ball
//! with centre `x_c`, with `t = x − x_c` and the disc area `A = π(R² − t²)`, `∫ y² dA = π(R² − t²)²/4`:
//!
//! ```text
//! ∫ dV     = π ∫ (R² − t²) dt            = π [R² t − t³/3]
//! ∫ x dV   = π ∫ (x_c + t)(R² − t²) dt    (∫ t (R² − t²) dt = R² t²/2 − t⁴/4)
//! ∫ x² dV  = π ∫ (x_c + t)²(R² − t²) dt   (∫ t² (R² − t²) dt = R² t³/3 − t⁵/5)
//! ∫ y² dV  = π/4 ∫ (R² − t²)² dt         = π/4 [R⁴ t − 2R² t³/3 + t⁵/5]
//! ```
//!
//! Then `m = ρV`, the centre offset is `x̄ = ∫x dV / V`, and with the slab integrals re-evaluated in
//! `x − x̄`: `I_axial = ρ · 2 ∫ y² dV`, `I_transverse = ρ (∫ (x − x̄)² dV + ∫ y² dV)`.
//!
//! # Principal axes
//!
//! `nalgebra::SymmetricEigen` of the tensor; moments sorted ascending with their axes, the third
//! axis negated if the frame has det < 0, so `principal_frame` is a proper rotation `R` with
//! `inertia = R diag(principal_moments) Rᵀ`. For a sphere (three equal moments) the frame is
//! arbitrary (the identity in practice); for two spheres the axis of symmetry is a principal axis
//! (the smallest moment in the pairs tested) and the transverse pair is any orthonormal pair.
//!
//! # Preconditions
//!
//! Inputs are validated by the caller: at least one member, radii ≥ 0, density > 0. An empty member
//! list trips a `debug_assert!`; in release it returns zero volume, mass and inertia, the centre at
//! the origin and the identity frame.

use nalgebra::{Matrix3, Rotation3, SymmetricEigen, UnitQuaternion, Vector3};
use std::f64::consts::PI;

/// Default number of Gauss–Legendre nodes in `cos θ` for [`InertiaRule::Union`] (the azimuth gets
/// twice as many). See the module documentation for the measured errors and cost.
pub const DEFAULT_ANGULAR_NODES: usize = 128;

/// Euler angles (roll, pitch, yaw, rad) of the fixed rotation applied to the angular grid of
/// [`InertiaRule::Union`], so its polar axis is not a coordinate axis (see the module docs).
/// Arbitrary generic values; any rotation gives the same limit.
pub const GRID_ROTATION: [f64; 3] = [0.4, 0.9, 1.3];

/// How the mass properties of a clump are computed from its member spheres.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(tag = "rule", rename_all = "snake_case", deny_unknown_fields)]
pub enum InertiaRule {
    /// The union of the spheres, each overlap counted once, by numerical integration.
    Union {
        /// Gauss–Legendre nodes in `cos θ`; the azimuth uses `2 * angular_nodes` trapezoid nodes.
        /// Values below 2 are raised to 2.
        angular_nodes: usize,
    },
    /// YADE's rule with `discretization = 0`: the sum of the full member spheres.
    SumOfMembers,
}

impl Default for InertiaRule {
    /// `Union` with [`DEFAULT_ANGULAR_NODES`] = 128. Measured relative mass error: ≤ 2e-15 for two
    /// half-overlapping spheres (R = 1 mm, d = 1 mm; < 1e-6 required), ≈ 1e-5–2e-5 for
    /// 25-sphere grains, where a grain takes ≈ 15–25 ms in release.
    fn default() -> Self {
        InertiaRule::Union {
            angular_nodes: DEFAULT_ANGULAR_NODES,
        }
    }
}

/// Mass properties of a rigid body.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct MassProperties {
    /// Volume, m³ (for `SumOfMembers` the summed member volumes).
    pub volume: f64,
    /// Mass, kg.
    pub mass: f64,
    /// Centre of mass, global frame, m.
    pub centre: Vector3<f64>,
    /// Inertia tensor about the centre of mass, global axes, kg·m².
    pub inertia: Matrix3<f64>,
    /// Principal moments, ascending, kg·m².
    pub principal_moments: Vector3<f64>,
    /// Rotates principal (body) axes into global axes:
    /// `inertia = R diag(principal_moments) Rᵀ`, `R` a proper rotation.
    pub principal_frame: UnitQuaternion<f64>,
}

/// Mass properties of the clump `members` (centre in the global frame, radius), m, of uniform
/// `density`, kg/m³, by `rule`. Callers pass at least one member (see the module docs).
pub fn mass_properties(
    members: &[(Vector3<f64>, f64)],
    density: f64,
    rule: InertiaRule,
) -> MassProperties {
    mass_properties_impl(members, density, rule, true)
}

/// Exact volume of the union of two spheres of radii `r1`, `r2` whose centres are `d` apart, m³:
/// `4/3 π (R₁³ + R₂³) − V_lens` (see [`two_sphere_union_exact`] for the derivation).
pub fn two_sphere_union_volume(r1: f64, r2: f64, d: f64) -> f64 {
    let slabs = two_sphere_slabs(r1, r2, d.abs());
    slabs_integral(&slabs, 0.0)[0]
}

/// Exact mass properties of the union of two spheres of radii `r1`, `r2` with centres `d` apart,
/// density `density`. Returns `(mass, x̄, I_axial, I_transverse)`: mass, kg; the centre of mass
/// offset from the centre of sphere 1 towards sphere 2 along the axis, m; the moment about the
/// axis; and the moment about any transverse axis through the centre of mass, kg·m². Derivation
/// by slices along the axis in the module documentation.
pub fn two_sphere_union_exact(r1: f64, r2: f64, d: f64, density: f64) -> (f64, f64, f64, f64) {
    let slabs = two_sphere_slabs(r1, r2, d.abs());
    let s0 = slabs_integral(&slabs, 0.0);
    let volume = s0[0];
    let offset = if volume > 0.0 { s0[1] / volume } else { 0.0 };
    let s = slabs_integral(&slabs, offset);
    (
        density * volume,
        offset,
        density * 2.0 * s[3],
        density * (s[2] + s[3]),
    )
}

// ---------------------------------------------------------------------------------------------
// Shared pieces
// ---------------------------------------------------------------------------------------------

/// Volume, first and second moments of a region about a reference point.
#[derive(Debug, Clone, Copy)]
struct Moments {
    volume: f64,
    first: Vector3<f64>,
    second: Matrix3<f64>,
}

impl Moments {
    /// A whole ball about its centre: `V = 4/3 π R³`, `F = 0`, `S = V R²/5 · 1`.
    fn ball(r: f64) -> Self {
        let volume = 4.0 / 3.0 * PI * r.powi(3);
        Moments {
            volume,
            first: Vector3::zeros(),
            second: Matrix3::identity() * (volume * r * r / 5.0),
        }
    }
}

/// `closed_form_pairs = false` is the plain ray rule, kept for the convergence tests.
fn mass_properties_impl(
    members: &[(Vector3<f64>, f64)],
    density: f64,
    rule: InertiaRule,
    closed_form_pairs: bool,
) -> MassProperties {
    debug_assert!(!members.is_empty(), "a clump needs at least one member");
    let parts: Vec<(Vector3<f64>, Moments)> = match rule {
        InertiaRule::Union { angular_nodes } => {
            union_parts(members, angular_nodes, closed_form_pairs)
        }
        InertiaRule::SumOfMembers => members
            .iter()
            .map(|&(c, r)| (c, Moments::ball(r)))
            .collect(),
    };
    let (volume, centre, second) = combine(&parts);
    let inertia = (Matrix3::identity() * second.trace() - second) * density;
    let (principal_moments, principal_frame) = principal_axes(&inertia);
    MassProperties {
        volume,
        mass: density * volume,
        centre,
        inertia,
        principal_moments,
        principal_frame,
    }
}

/// Sums per-member moments (each about its own member centre) into the volume, the centre and
/// the second moment about the centre.
fn combine(parts: &[(Vector3<f64>, Moments)]) -> (f64, Vector3<f64>, Matrix3<f64>) {
    let Some(&(origin, _)) = parts.first() else {
        return (0.0, Vector3::zeros(), Matrix3::zeros());
    };
    let volume: f64 = parts.iter().map(|(_, m)| m.volume).sum();
    if volume <= 0.0 {
        return (0.0, origin, Matrix3::zeros());
    }
    let first: Vector3<f64> = parts
        .iter()
        .map(|(c, m)| (c - origin) * m.volume + m.first)
        .sum();
    let centre = origin + first / volume;
    let mut second = Matrix3::zeros();
    for (c, m) in parts {
        let a = c - centre;
        let af = a * m.first.transpose();
        second += m.second + af + af.transpose() + a * a.transpose() * m.volume;
    }
    (volume, centre, (second + second.transpose()) * 0.5)
}

/// Principal moments (ascending) and the proper rotation whose columns are the principal axes.
fn principal_axes(inertia: &Matrix3<f64>) -> (Vector3<f64>, UnitQuaternion<f64>) {
    let eig = SymmetricEigen::new(*inertia);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let moments = Vector3::from_fn(|i, _| eig.eigenvalues[order[i]]);
    let mut axes = Matrix3::from_fn(|i, j| eig.eigenvectors[(i, order[j])]);
    if axes.determinant() < 0.0 {
        axes.column_mut(2).neg_mut();
    }
    let frame = UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(axes));
    (moments, frame)
}

// ---------------------------------------------------------------------------------------------
// Union by rays
// ---------------------------------------------------------------------------------------------

/// Gauss–Legendre nodes and weights on [−1, 1], ascending, by Newton iteration on the Legendre
/// polynomial `P_n` (three-term recurrence; `P_n' = n (x P_n − P_{n−1}) / (x² − 1)`;
/// `w = 2 / ((1 − x²) P_n'²)`). Written by hand because it is a few lines and avoids a dependency.
fn gauss_legendre(n: usize) -> Vec<(f64, f64)> {
    let mut out = vec![(0.0, 0.0); n];
    let nf = n as f64;
    for i in 0..n.div_ceil(2) {
        // Initial guess close to the i-th largest root (Tricomi).
        let mut x = (PI * (i as f64 + 0.75) / (nf + 0.5)).cos();
        let mut dp = 1.0;
        for _ in 0..100 {
            let (mut p_prev, mut p) = (1.0, x);
            for k in 2..=n {
                let kf = k as f64;
                let p_next = ((2.0 * kf - 1.0) * x * p - (kf - 1.0) * p_prev) / kf;
                p_prev = p;
                p = p_next;
            }
            dp = nf * (x * p - p_prev) / (x * x - 1.0);
            let dx = p / dp;
            x -= dx;
            if dx.abs() <= 4.0 * f64::EPSILON {
                break;
            }
        }
        let w = 2.0 / ((1.0 - x * x) * dp * dp);
        out[i] = (-x, w);
        out[n - 1 - i] = (x, w);
    }
    out
}

/// The angular grid: unit directions and weights (sum 4π), Gauss–Legendre in `cos θ` (n nodes)
/// times trapezoid in `φ` (2n nodes), rotated by [`GRID_ROTATION`].
fn directions(n: usize) -> Vec<(Vector3<f64>, f64)> {
    let [roll, pitch, yaw] = GRID_ROTATION;
    let rot = Rotation3::from_euler_angles(roll, pitch, yaw);
    let m = 2 * n;
    let dphi = 2.0 * PI / m as f64;
    let azimuths: Vec<(f64, f64)> = (0..m).map(|j| (j as f64 * dphi).sin_cos()).collect();
    let mut out = Vec::with_capacity(n * m);
    for (cos_t, w) in gauss_legendre(n) {
        let sin_t = (1.0 - cos_t * cos_t).max(0.0).sqrt();
        for &(sin_p, cos_p) in &azimuths {
            let u = rot * Vector3::new(sin_t * cos_p, sin_t * sin_p, cos_t);
            out.push((u, w * dphi));
        }
    }
    out
}

/// `∫_a^b r^m dr` for `m = 2, 3, 4`.
#[inline]
fn radial_moments(a: f64, b: f64) -> [f64; 3] {
    let (a2, b2) = (a * a, b * b);
    let (a3, b3) = (a2 * a, b2 * b);
    [
        (b3 - a3) / 3.0,
        (b3 * b - a3 * a) / 4.0,
        (b3 * b2 - a3 * a2) / 5.0,
    ]
}

#[inline]
fn add3(acc: &mut [f64; 3], q: [f64; 3]) {
    for (s, v) in acc.iter_mut().zip(q) {
        *s += v;
    }
}

/// Radial moments of `[0, r] \ ∪ intervals` (intervals already clipped to `[0, r]`).
fn remaining_moments(intervals: &mut [(f64, f64)], r: f64) -> [f64; 3] {
    intervals.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut q = [0.0; 3];
    let mut cursor = 0.0f64;
    for &(lo, hi) in intervals.iter() {
        if lo > cursor {
            add3(&mut q, radial_moments(cursor, lo));
        }
        cursor = cursor.max(hi);
    }
    if r > cursor {
        add3(&mut q, radial_moments(cursor, r));
    }
    q
}

/// `Σ_j m(I_j) − m(∪_j I_j)`: radial moments of the multiply covered part of the ray, with
/// multiplicity. After sorting by start, interval `i` meets the union of the earlier ones in
/// `[lo_i, min(hi_i, max_{p<i} hi_p)]`.
fn excess_moments(intervals: &mut [(f64, f64)]) -> [f64; 3] {
    let mut q = [0.0; 3];
    if intervals.len() < 2 {
        return q;
    }
    intervals.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let mut cursor = f64::NEG_INFINITY;
    for &(lo, hi) in intervals.iter() {
        let top = hi.min(cursor);
        if top > lo {
            add3(&mut q, radial_moments(lo, top));
        }
        cursor = cursor.max(hi);
    }
    q
}

/// Moments of `B(0, rk) ∩ B(e, rj)` about the origin, `e ≠ 0`, by the slice formulas on the axis
/// `ê = e/|e|`: ball `j` gives the slices with `x < h`, ball `k` those with `x > h`.
fn lens(rk: f64, rj: f64, e: Vector3<f64>) -> Moments {
    let d = e.norm();
    let h = (d * d + rk * rk - rj * rj) / (2.0 * d);
    let a = ball_slab(d, rj, f64::NEG_INFINITY, h);
    let b = ball_slab(0.0, rk, h, f64::INFINITY);
    let s: [f64; 4] = std::array::from_fn(|i| a[i] + b[i]);
    let u = e / d;
    let uu = u * u.transpose();
    Moments {
        volume: s[0],
        first: u * s[1],
        second: uu * s[2] + (Matrix3::identity() - uu) * s[3],
    }
}

/// Per kept member: its centre and the moments, about that centre, of the part it owns.
fn union_parts(
    members: &[(Vector3<f64>, f64)],
    angular_nodes: usize,
    closed_form_pairs: bool,
) -> Vec<(Vector3<f64>, Moments)> {
    let n = angular_nodes.max(2);
    // Members inside another member add nothing to the union; of identical members keep the first.
    let kept: Vec<(Vector3<f64>, f64)> = members
        .iter()
        .enumerate()
        .filter(|&(i, &(ci, ri))| {
            !members
                .iter()
                .enumerate()
                .any(|(j, &(cj, rj))| j != i && (ci - cj).norm() + ri <= rj && (ri < rj || j < i))
        })
        .map(|(_, &m)| m)
        .collect();

    let mut grid: Option<Vec<(Vector3<f64>, f64)>> = None;
    let mut parts = Vec::with_capacity(kept.len());
    let mut intervals: Vec<(f64, f64)> = Vec::new();
    for (k, &(ck, rk)) in kept.iter().enumerate() {
        // Earlier members that overlap this one: (e = c_k − c_j, |e|² − R_j², R_j).
        let earlier: Vec<(Vector3<f64>, f64, f64)> = kept[..k]
            .iter()
            .filter(|&&(cj, rj)| (ck - cj).norm() < rk + rj)
            .map(|&(cj, rj)| {
                let e = ck - cj;
                (e, e.norm_squared() - rj * rj, rj)
            })
            .collect();
        if earlier.is_empty() {
            parts.push((ck, Moments::ball(rk)));
            continue;
        }
        let mut owned = if closed_form_pairs {
            let mut m = Moments::ball(rk);
            for &(e, _, rj) in &earlier {
                let l = lens(rk, rj, -e);
                m.volume -= l.volume;
                m.first -= l.first;
                m.second -= l.second;
            }
            m
        } else {
            Moments {
                volume: 0.0,
                first: Vector3::zeros(),
                second: Matrix3::zeros(),
            }
        };

        let grid = grid.get_or_insert_with(|| directions(n));
        let (mut v, mut f) = (0.0, Vector3::zeros());
        // Upper triangle of Σ w q₄ u uᵀ: xx, yy, zz, xy, xz, yz.
        let mut s = [0.0f64; 6];
        for &(u, w) in grid.iter() {
            intervals.clear();
            for &(e, cc, _) in &earlier {
                let b = u.dot(&e);
                let disc = b * b - cc;
                if disc <= 0.0 {
                    continue;
                }
                let root = disc.sqrt();
                let lo = (-b - root).max(0.0);
                let hi = (-b + root).min(rk);
                if hi > lo {
                    intervals.push((lo, hi));
                }
            }
            let q = if closed_form_pairs {
                if intervals.len() < 2 {
                    continue;
                }
                excess_moments(&mut intervals)
            } else {
                remaining_moments(&mut intervals, rk)
            };
            v += w * q[0];
            f += u * (w * q[1]);
            let wq = w * q[2];
            s[0] += wq * u.x * u.x;
            s[1] += wq * u.y * u.y;
            s[2] += wq * u.z * u.z;
            s[3] += wq * u.x * u.y;
            s[4] += wq * u.x * u.z;
            s[5] += wq * u.y * u.z;
        }
        owned.volume += v;
        owned.first += f;
        owned.second += Matrix3::new(s[0], s[3], s[4], s[3], s[1], s[5], s[4], s[5], s[2]);
        parts.push((ck, owned));
    }
    parts
}

// ---------------------------------------------------------------------------------------------
// Axisymmetric slices (exact formulas)
// ---------------------------------------------------------------------------------------------

/// `∫ [1, x, x², y²] dV` over the part of the ball with centre `x = xc` on the axis and radius `r`
/// between the planes `x = a` and `x = b` (clipped to the ball), by the slice formulas of the
/// module documentation.
fn ball_slab(xc: f64, r: f64, a: f64, b: f64) -> [f64; 4] {
    let (a, b) = (a.max(xc - r), b.min(xc + r));
    if b <= a {
        return [0.0; 4];
    }
    let r2 = r * r;
    let antiderivatives = |t: f64| {
        let (t2, t3) = (t * t, t * t * t);
        [
            r2 * t - t3 / 3.0,
            r2 * t2 / 2.0 - t2 * t2 / 4.0,
            r2 * t3 / 3.0 - t3 * t2 / 5.0,
            r2 * r2 * t - 2.0 * r2 * t3 / 3.0 + t3 * t2 / 5.0,
        ]
    };
    let (fa, fb) = (antiderivatives(a - xc), antiderivatives(b - xc));
    let g: [f64; 4] = std::array::from_fn(|i| fb[i] - fa[i]);
    [
        PI * g[0],
        PI * (xc * g[0] + g[1]),
        PI * (xc * xc * g[0] + 2.0 * xc * g[1] + g[2]),
        PI / 4.0 * g[3],
    ]
}

/// A ball's slab: (centre on the axis, radius, from, to).
type Slab = (f64, f64, f64, f64);

/// Slabs making up the union of ball(0, r1) and ball(d, r2), `d ≥ 0`.
fn two_sphere_slabs(r1: f64, r2: f64, d: f64) -> [Slab; 2] {
    if d <= 0.0 {
        let r = r1.max(r2);
        return [(0.0, r, -r, r), (0.0, 0.0, 0.0, 0.0)];
    }
    let h = (d * d + r1 * r1 - r2 * r2) / (2.0 * d);
    [(0.0, r1, -r1, h), (d, r2, h, d + r2)]
}

/// `∫ [1, x', x'², y²] dV` over the slabs, with `x' = x − shift`.
fn slabs_integral(slabs: &[Slab], shift: f64) -> [f64; 4] {
    let mut s = [0.0; 4];
    for &(xc, r, a, b) in slabs {
        let m = ball_slab(xc - shift, r, a - shift, b - shift);
        for (acc, v) in s.iter_mut().zip(m) {
            *acc += v;
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    const RHO: f64 = 2650.0;

    fn rel(a: f64, b: f64) -> f64 {
        (a - b).abs() / b.abs()
    }

    /// Exact union of spheres whose centres lie on one axis (axisymmetric): the slice radius² is
    /// `max_k R_k² − (x − x_k)²`, whose maximiser changes only at the pairwise radical planes, so
    /// between consecutive breakpoints one ball's slab is integrated exactly. Returns
    /// `(V, x̄, ∫(y²+z²) dV, ∫((x−x̄)² + y²) dV)`.
    fn collinear_union_exact(balls: &[(f64, f64)]) -> (f64, f64, f64, f64) {
        let mut cuts: Vec<f64> = balls.iter().flat_map(|&(x, r)| [x - r, x + r]).collect();
        for (i, &(xi, ri)) in balls.iter().enumerate() {
            for &(xj, rj) in &balls[i + 1..] {
                if xi != xj {
                    cuts.push((ri * ri - rj * rj + xj * xj - xi * xi) / (2.0 * (xj - xi)));
                }
            }
        }
        cuts.sort_by(f64::total_cmp);
        let mut slabs = Vec::new();
        for w in cuts.windows(2) {
            let mid = 0.5 * (w[0] + w[1]);
            let (xk, rk) = balls
                .iter()
                .copied()
                .max_by(|a, b| {
                    (a.1 * a.1 - (mid - a.0).powi(2)).total_cmp(&(b.1 * b.1 - (mid - b.0).powi(2)))
                })
                .unwrap();
            if w[1] > w[0] && rk * rk > (mid - xk).powi(2) {
                slabs.push((xk, rk, w[0], w[1]));
            }
        }
        let s0 = slabs_integral(&slabs, 0.0);
        let xbar = s0[1] / s0[0];
        let s = slabs_integral(&slabs, xbar);
        (s0[0], xbar, 2.0 * s[3], s[2] + s[3])
    }

    /// Members along the unit axis `axis` from `origin`, at signed distances `x_k`.
    fn along(
        origin: Vector3<f64>,
        axis: Vector3<f64>,
        balls: &[(f64, f64)],
    ) -> Vec<(Vector3<f64>, f64)> {
        balls.iter().map(|&(x, r)| (origin + axis * x, r)).collect()
    }

    /// Largest relative error of (mass, centre, I_axial, I_transverse, tensor) against an
    /// axisymmetric exact result `(V, x̄, I_a/ρ, I_t/ρ)`.
    fn axisymmetric_errors(
        p: &MassProperties,
        origin: Vector3<f64>,
        axis: Vector3<f64>,
        exact: (f64, f64, f64, f64),
        length: f64,
    ) -> [f64; 5] {
        let (v, xbar, ia, it) = exact;
        let (ia, it) = (RHO * ia, RHO * it);
        let tensor = Matrix3::identity() * it + axis * axis.transpose() * (ia - it);
        let transverse = (Matrix3::identity() - axis * axis.transpose()) * p.inertia;
        [
            rel(p.mass, RHO * v),
            (p.centre - (origin + axis * xbar)).norm() / length,
            rel(axis.dot(&(p.inertia * axis)), ia),
            rel(0.5 * transverse.trace(), it),
            (p.inertia - tensor).norm() / tensor.norm(),
        ]
    }

    fn generic_axis() -> Vector3<f64> {
        Vector3::new(1.0, 2.0, 3.0).normalize()
    }

    fn max5(e: [f64; 5]) -> f64 {
        e.into_iter().fold(0.0, f64::max)
    }

    /// Reproducible pseudo-random numbers in [0, 1) (a 64-bit LCG; the test needs no statistics).
    fn lcg(state: &mut u64) -> f64 {
        *state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        (*state >> 11) as f64 / (1u64 << 53) as f64
    }

    /// A sand-grain-like clump: 25 spheres of radius 0.3–0.6 mm with centres in a 2 × 1.4 × 1 mm
    /// box, far from the origin; about half of the summed member volume is overlap.
    fn grain(seed: u64) -> Vec<(Vector3<f64>, f64)> {
        let mut st = seed;
        let offset = Vector3::new(0.01, 0.02, 0.03);
        (0..25)
            .map(|_| {
                let c = Vector3::new(
                    (lcg(&mut st) - 0.5) * 2.0e-3,
                    (lcg(&mut st) - 0.5) * 1.4e-3,
                    (lcg(&mut st) - 0.5) * 1.0e-3,
                );
                (offset + c, 0.3e-3 + 0.3e-3 * lcg(&mut st))
            })
            .collect()
    }

    #[test]
    fn gauss_legendre_is_exact_to_degree_2n_minus_1() {
        for n in [1usize, 2, 5, 16, 128, 400] {
            let nodes = gauss_legendre(n);
            let total: f64 = nodes.iter().map(|&(_, w)| w).sum();
            // Sum of n weights, each rounded: a few ulps times n.
            assert!((total - 2.0).abs() < 1e-13, "n={n}: Σw = {total}");
            assert!(nodes.windows(2).all(|w| w[0].0 < w[1].0));
            let deg = 2 * n - 2;
            let q: f64 = nodes.iter().map(|&(x, w)| w * x.powi(deg as i32)).sum();
            let exact = 2.0 / (deg as f64 + 1.0);
            // Exact for degree ≤ 2n − 1; the tolerance is round-off of an n-term sum.
            assert!(rel(q, exact) < 1e-12, "n={n}: ∫x^{deg} = {q} vs {exact}");
        }
    }

    #[test]
    fn single_sphere_is_exact() {
        let (c, r) = (Vector3::new(0.3, -0.2, 0.1), 0.8e-3);
        for rule in [InertiaRule::default(), InertiaRule::SumOfMembers] {
            let p = mass_properties(&[(c, r)], RHO, rule);
            let v = 4.0 / 3.0 * PI * r.powi(3);
            let i = 0.4 * RHO * v * r * r;
            // Closed form: only the rounding of a few products.
            assert!(rel(p.volume, v) < 1e-15);
            assert!(rel(p.mass, RHO * v) < 1e-15);
            assert_eq!(p.centre, c);
            assert!((p.inertia - Matrix3::identity() * i).norm() < 1e-15 * i);
            assert!((p.principal_moments - Vector3::repeat(i)).norm() < 1e-15 * i);
            // Degenerate: any frame is right; it must still be a proper rotation.
            assert!(
                (p.principal_frame
                    .to_rotation_matrix()
                    .matrix()
                    .determinant()
                    - 1.0)
                    .abs()
                    < 1e-14
            );
        }
    }

    #[test]
    fn two_sphere_formulas_match_classical_lens_and_limits() {
        // Classical lens volume π (R+r−d)² (d² + 2dr − 3r² + 2dR + 6rR − 3R²) / (12 d).
        for &(r1, r2, d) in &[
            (1.0e-3f64, 1.0e-3, 1.0e-3),
            (1.0e-3, 0.6e-3, 1.1e-3),
            (0.5, 0.9, 0.7),
        ] {
            let lens_v = PI
                * (r1 + r2 - d).powi(2)
                * (d * d + 2.0 * d * r2 - 3.0 * r2 * r2 + 2.0 * d * r1 + 6.0 * r1 * r2
                    - 3.0 * r1 * r1)
                / (12.0 * d);
            let union = 4.0 / 3.0 * PI * (r1.powi(3) + r2.powi(3)) - lens_v;
            // Two different closed forms: round-off only (the lens is a small difference).
            assert!(rel(two_sphere_union_volume(r1, r2, d), union) < 1e-13);
            // The slab routine for collinear spheres (independent breakpoint search) agrees.
            let (v, xbar, ia, it) = collinear_union_exact(&[(0.0, r1), (d, r2)]);
            let (m, off, ia2, it2) = two_sphere_union_exact(r1, r2, d, RHO);
            assert!(rel(m, RHO * v) < 1e-14 && rel(off, xbar) < 1e-13);
            assert!(rel(ia2, RHO * ia) < 1e-13 && rel(it2, RHO * it) < 1e-13);
        }
        // Disjoint: two full balls, parallel-axis theorem.
        let (r1, r2, d) = (1.0f64, 0.5f64, 2.0);
        let (m1, m2) = (4.0 / 3.0 * PI * r1.powi(3), 4.0 / 3.0 * PI * r2.powi(3));
        let (m, off, ia, it) = two_sphere_union_exact(r1, r2, d, 1.0);
        let x = m2 * d / (m1 + m2);
        assert!(rel(m, m1 + m2) < 1e-14 && rel(off, x) < 1e-14);
        assert!(rel(ia, 0.4 * (m1 * r1 * r1 + m2 * r2 * r2)) < 1e-14);
        let it_exact = 0.4 * (m1 * r1 * r1 + m2 * r2 * r2) + m1 * x * x + m2 * (d - x).powi(2);
        assert!(rel(it, it_exact) < 1e-14);
        // Contained (either way round) and concentric: the big ball.
        for (r1, r2, d, big, centre) in [
            (1.0, 0.3, 0.5, 1.0, 0.0),
            (0.3, 1.0, 0.5, 1.0, 0.5),
            (0.4, 0.9, 0.0, 0.9, 0.0),
        ] {
            let (m, off, ia, it) = two_sphere_union_exact(r1, r2, d, 1.0);
            let mb = 4.0 / 3.0 * PI * f64::powi(big, 3);
            assert!(rel(m, mb) < 1e-14 && (off - centre).abs() < 1e-14);
            assert!(rel(ia, 0.4 * mb * big * big) < 1e-14 && rel(it, 0.4 * mb * big * big) < 1e-14);
        }
    }

    #[test]
    fn yade_figure_for_two_half_overlapping_spheres() {
        // R = 1 mm, d = 1 mm: union = 8π/3 − 5π/12 = 27π/12 mm³ = 7.068583e-9 m³. The exact mass
        // 1.873175e-05 kg quoted for this pair as YADE's figure is this volume at 2650 kg/m³
        // (quartz), so that is the density behind it (2700 would give 1.908518e-05). Tolerance:
        // half a unit in the 7th significant digit quoted.
        let (m, ..) = two_sphere_union_exact(1e-3, 1e-3, 1e-3, RHO);
        assert!((m - 1.873175e-5).abs() < 0.5e-11, "exact mass {m:e}");
        // SumOfMembers counts the lens twice: 8π/3 / (27π/12) = 32/27 = 1.185185 (+18.5 %).
        let members = [
            (Vector3::zeros(), 1e-3),
            (Vector3::new(1e-3, 0.0, 0.0), 1e-3),
        ];
        let sum = mass_properties(&members, RHO, InertiaRule::SumOfMembers);
        assert!(rel(sum.mass / m, 32.0 / 27.0) < 1e-14);
        assert!((sum.mass / m - 1.185).abs() < 5e-4);
        // SumOfMembers inertia: 2 × (2/5 m R²) axially; transverse adds 2 m (d/2)².
        let mk = RHO * 4.0 / 3.0 * PI * 1e-9;
        let ia = 2.0 * 0.4 * mk * 1e-6;
        let it = ia + 2.0 * mk * 0.25e-6;
        assert!(rel(sum.principal_moments[0], ia) < 1e-13);
        assert!(
            rel(sum.principal_moments[1], it) < 1e-13 && rel(sum.principal_moments[2], it) < 1e-13
        );
        assert!((sum.centre - Vector3::new(0.5e-3, 0.0, 0.0)).norm() < 1e-18);
    }

    #[test]
    fn union_of_two_spheres_matches_lens_formulas() {
        let origin = Vector3::new(0.1, 0.2, -0.3);
        for &(r1, r2, d) in &[(1.0e-3, 1.0e-3, 1.0e-3), (1.0e-3, 0.6e-3, 1.1e-3)] {
            let (m, off, ia, it) = two_sphere_union_exact(r1, r2, d, 1.0);
            for axis in [Vector3::x(), Vector3::z(), generic_axis()] {
                let members = along(origin, axis, &[(0.0, r1), (d, r2)]);
                let p = mass_properties(&members, RHO, InertiaRule::default());
                let e = axisymmetric_errors(&p, origin, axis, (m, off, ia, it), r1);
                // Required < 1e-6; the pair is in closed form, so this is round-off (seen ≤ 2e-14).
                assert!(max5(e) < 1e-12, "{r1} {r2} {d} {axis:?}: {e:?}");
                // The axis of symmetry has the smallest moment for these elongated pairs.
                let a = p.principal_frame * Vector3::x();
                assert!(a.dot(&axis).abs() > 1.0 - 1e-12);
            }
        }
    }

    #[test]
    fn plain_ray_quadrature_converges_algebraically() {
        // The plain ownership rule (no closed-form lenses) on the two pairs. The integrand has
        // kinks, so the error falls algebraically and with oscillating sign; to see the trend
        // through the oscillation we take the largest error (mass, centre, both moments) over
        // three orientations of the pair. Observed for n = 32, 64, 128, 256:
        //   equal pair   1.2e-4, 1.4e-5, 3.8e-6, 5.9e-7  (order ≈ 2.6 overall)
        //   unequal pair 2.7e-4, 3.5e-5, 1.5e-5, 3.9e-6  (order ≈ 2.0: the rays from the small
        //                sphere graze the big one inside the small ball, a square-root edge)
        // so O(n⁻²)–O(n⁻²·⁵): 1e-6 needs n ≥ 256 (equal) or > 384 (unequal), which is why the pairs
        // are done in closed form.
        let origin = Vector3::new(0.1, 0.2, -0.3);
        let axes = [
            Vector3::x(),
            generic_axis(),
            Vector3::new(0.3, -0.7, 0.2).normalize(),
        ];
        for &(r1, r2, d) in &[(1.0e-3, 1.0e-3, 1.0e-3), (1.0e-3, 0.6e-3, 1.1e-3)] {
            let exact = two_sphere_union_exact(r1, r2, d, 1.0);
            let err = |n: usize| {
                axes.iter()
                    .map(|&axis| {
                        let members = along(origin, axis, &[(0.0, r1), (d, r2)]);
                        let rule = InertiaRule::Union { angular_nodes: n };
                        let p = mass_properties_impl(&members, RHO, rule, false);
                        max5(axisymmetric_errors(&p, origin, axis, exact, r1))
                    })
                    .fold(0.0, f64::max)
            };
            let e: Vec<f64> = [32, 64, 128, 256].into_iter().map(err).collect();
            // Each doubling must cut the error (observed 2.3–8.6×; 1/0.7 leaves room for the
            // oscillation), and over three doublings order > 5/3 (observed 2.0–2.6).
            for w in e.windows(2) {
                assert!(w[1] < 0.7 * w[0], "r2 = {r2}: {e:?}");
            }
            assert!(e[3] < e[0] / 32.0, "r2 = {r2}: {e:?}");
        }
    }

    #[test]
    fn triple_overlap_converges() {
        // Three collinear spheres where the first and last also overlap, so part of the third
        // sphere's rays cross two earlier spheres and that part goes through the quadrature.
        // Exact result by slices. Largest error over mass, centre and moments, observed for
        // n = 32, 64, 128, 256: 1.2e-4, 2.9e-5, 3.9e-6, 6.9e-7 (order ≈ 2.5).
        let balls = [(0.0, 1.0e-3), (0.8e-3, 0.9e-3), (1.5e-3, 1.0e-3)];
        let exact = collinear_union_exact(&balls);
        let origin = Vector3::new(-0.02, 0.05, 0.01);
        let axis = Vector3::new(0.3, -0.7, 0.2).normalize();
        let members = along(origin, axis, &balls);
        let err = |n: usize| {
            let p = mass_properties(&members, RHO, InertiaRule::Union { angular_nodes: n });
            max5(axisymmetric_errors(&p, origin, axis, exact, 1e-3))
        };
        let e: Vec<f64> = [32, 64, 128, 256].into_iter().map(err).collect();
        // Observed 4–7× per doubling; 1/0.5 leaves room for the oscillation.
        for w in e.windows(2) {
            assert!(w[1] < 0.5 * w[0], "{e:?}");
        }
        // At the default n = 128: observed 3.9e-6 on this axis (up to 8e-6 on others).
        assert!(e[2] < 1e-5, "{e:?}");
    }

    #[test]
    fn l_shaped_clump_principal_frame() {
        let r = 0.5e-3;
        let members = [
            (Vector3::new(0.0, 0.0, 0.0), r),
            (Vector3::new(0.7e-3, 0.0, 0.0), r),
            (Vector3::new(0.0, 0.8e-3, 0.0), 0.8 * r),
        ];
        // Rotate the L off the coordinate planes so no tensor entry is trivially zero.
        let q = UnitQuaternion::from_euler_angles(0.3, -0.5, 1.1);
        let shift = Vector3::new(0.2, 0.1, 0.05);
        let members: Vec<_> = members.iter().map(|&(c, r)| (shift + q * c, r)).collect();
        for rule in [InertiaRule::default(), InertiaRule::SumOfMembers] {
            let p = mass_properties(&members, RHO, rule);
            let rm = p.principal_frame.to_rotation_matrix().into_inner();
            // A unit quaternion's matrix: orthonormal to round-off; det +1 (proper rotation).
            assert!((rm.determinant() - 1.0).abs() < 1e-14);
            let pm = p.principal_moments;
            assert!(pm[0] <= pm[1] && pm[1] <= pm[2]);
            assert!(pm[0] < 0.99 * pm[2], "an L is not a sphere: {pm:?}");
            let back = rm * Matrix3::from_diagonal(&pm) * rm.transpose();
            // Eigen-decomposition and quaternion round trip: a few dozen ulps of ‖I‖.
            let err = (back - p.inertia).norm() / p.inertia.norm();
            assert!(err < 1e-12, "{rule:?}: {err:e}");
            // Each principal axis is an eigenvector with its moment.
            for i in 0..3 {
                let a = rm.column(i).into_owned();
                assert!((p.inertia * a - a * pm[i]).norm() < 1e-12 * p.inertia.norm());
            }
        }
    }

    #[test]
    fn sphere_inside_another_gives_the_big_sphere() {
        let big = (Vector3::new(0.01, 0.0, 0.0), 1.0e-3);
        let small = (Vector3::new(0.01, 0.4e-3, 0.3e-3), 0.5e-3);
        let tangent = (Vector3::new(0.01 + 0.6e-3, 0.0, 0.0), 0.4e-3); // touches from inside
        let v = 4.0 / 3.0 * PI * 1e-9;
        let i = 0.4 * RHO * v * 1e-6;
        for members in [
            vec![small, big],
            vec![big, small, tangent],
            vec![big, big, small],
            vec![small, small, big, big],
        ] {
            let p = mass_properties(&members, RHO, InertiaRule::default());
            // Closed form after dropping the contained members: round-off only.
            assert!(rel(p.volume, v) < 1e-14, "{members:?}");
            assert!((p.centre - big.0).norm() < 1e-15);
            assert!((p.inertia - Matrix3::identity() * i).norm() < 1e-14 * i);
        }
        // Identical members count once; concentric members give the larger one.
        let p = mass_properties(&[big, (big.0, 0.7e-3)], RHO, InertiaRule::default());
        assert!(rel(p.volume, v) < 1e-14);
    }

    #[test]
    fn random_grain_is_consistent() {
        // 25 members; the default takes ≈ 15–25 ms in release (not asserted).
        for seed in [1u64, 7] {
            let g = grain(seed);
            let union = mass_properties(&g, RHO, InertiaRule::default());
            let sum = mass_properties(&g, RHO, InertiaRule::SumOfMembers);
            let biggest = g
                .iter()
                .map(|m| 4.0 / 3.0 * PI * m.1.powi(3))
                .fold(0.0, f64::max);
            assert!(union.volume > biggest && union.volume < 0.9 * sum.volume);
            assert!(union.principal_moments[0] > 0.0);
            assert_eq!(union.inertia, union.inertia.transpose());
            // The plain rule and the closed-form pairs are the same integral: they agree to the
            // quadrature error (≈ 1e-5–2e-5 at n = 128 for such grains, see the module docs).
            let plain = mass_properties_impl(&g, RHO, InertiaRule::default(), false);
            assert!(rel(plain.mass, union.mass) < 1e-4);
            assert!((plain.inertia - union.inertia).norm() < 1e-4 * union.inertia.norm());
            assert!((plain.centre - union.centre).norm() < 1e-4 * 1e-3);
            // Members far from the origin: the centre lies inside the grain's box.
            let d = union.centre - Vector3::new(0.01, 0.02, 0.03);
            assert!(d.abs().max() < 1e-3);
        }
    }

    #[test]
    #[cfg_attr(debug_assertions, should_panic(expected = "at least one member"))]
    fn empty_member_list() {
        let p = mass_properties(&[], RHO, InertiaRule::default());
        assert_eq!(p.mass, 0.0);
        assert_eq!(p.inertia, Matrix3::zeros());
        assert_eq!(p.principal_frame, UnitQuaternion::identity());
    }

    #[test]
    fn rule_serde_round_trip() {
        let rules = [InertiaRule::default(), InertiaRule::SumOfMembers];
        for rule in rules {
            let text = serde_json::to_string(&rule).unwrap();
            assert_eq!(serde_json::from_str::<InertiaRule>(&text).unwrap(), rule);
        }
        let union: InertiaRule =
            serde_json::from_str(r#"{"rule":"union","angular_nodes":64}"#).unwrap();
        assert_eq!(union, InertiaRule::Union { angular_nodes: 64 });
        assert!(serde_json::from_str::<InertiaRule>(r#"{"rule":"union","nodes":64}"#).is_err());
    }
}
