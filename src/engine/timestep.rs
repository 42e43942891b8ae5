//! The critical time step of the contacts touching now: the rule of PFC's automatic time step and
//! of YADE's `GlobalStiffnessTimeStepper`, as opposed to the a-priori bound of
//! `scenario::shear::specimen::critical_dt` (every member sphere of a grain touching at once with
//! its stiffest possible contact).
//!
//! Per body `b`: translation `√(m_b/K_b)` and rotation `√(I_min,b/R_b)`, with
//! `K_b = Σ k` and `R_b = Σ k·a²` over the body's touching contacts and intact bonds, `k` the
//! contact's largest spring (`max(kn, ks)`, or the law's time-step stiffness if larger: the
//! viscous dashpot's reduction, Hertz at its reference overlap) and `a = |x_s − x_b| + r_s` the
//! lever of member sphere `s` (as the bound takes it); a bond adds its section's stiffnesses
//! `max(kn̄, ks̄)·A` and, to `R_b`, its bending `max(kn̄·I, ks̄·J)`; a rolling-resistance spring
//! adds its `kr` to `R_b`. So that a body about to touch is not counted as free, `K_b` and `R_b`
//! are at least those of the stiffest single contact its candidate pairs (the Verlet lists)
//! could make. With the leapfrog stable for `dt` up to
//! `√2 ×` this step (the Gershgorin bound of [`crate::scenario::shear::specimen::critical_dt`]
//! holds for any `K_b`), a safety factor below 1 leaves room for the contacts to stiffen by
//! `2/safety²` before the step is unstable.
//!
//! [`of_near`] counts instead every pair of the near lists, touching or not, at its stiffest: no
//! other pair can touch before those lists are built again, so a step taken from them when they
//! are built is stable by construction until then (`run.dt_rule = "adaptive"` during the
//! compaction).

use super::contacts::PairList;
use super::world::World;
use crate::physics::contact::{rolling_rrlinear, PairLaw};

/// The smallest per-body critical step over the bodies that touch or may touch something.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactStep {
    /// Seconds.
    pub dt: f64,
    /// The body that sets it, its touching contacts and intact bonds, and its member spheres.
    pub body: usize,
    pub contacts: u32,
    pub members: u32,
    /// True when the rotation, not the translation, sets it.
    pub rotation: bool,
}

/// The critical step of the contacts touching now (see the module text); `None` when no body
/// touches or may touch anything (a free cloud, whose step no contact limits).
pub fn of_contacts(w: &World) -> Option<ContactStep> {
    critical(w, Count::Touching)
}

/// The critical step of every pair of the near lists (as they were last built: call it after
/// [`World::compute_forces`]), touching or not, each at its stiffest (`max(kn, ks)`, the law's
/// time-step stiffness if larger), and the intact bonds. The near lists hold every pair that can
/// touch before their next build, so a step taken from this when they are built is stable by
/// construction until the next build. `ContactStep::contacts` counts the pairs; `None` when no
/// pair is near (none can touch before then).
pub fn of_near(w: &World) -> Option<ContactStep> {
    critical(w, Count::Near)
}

/// Which pairs the step counts.
#[derive(Clone, Copy, PartialEq)]
enum Count {
    /// The touching ones, at their own springs; a body is at least as stiff as its stiffest
    /// candidate.
    Touching,
    /// Every pair of the near lists, at its stiffest.
    Near,
}

fn critical(w: &World, count_as: Count) -> Option<ContactStep> {
    let sp = &w.state.spheres;
    let bd = &w.state.bodies;
    let nb = bd.mass.len();
    let mut kt = vec![0.0f64; nb];
    let mut kr = vec![0.0f64; nb];
    // The stiffest single candidate contact of the body, translation and rotation.
    let mut ft = vec![0.0f64; nb];
    let mut fr = vec![0.0f64; nb];
    let mut count = vec![0u32; nb];
    let every = count_as == Count::Near;
    // The shear spring a contact's rolling spring is taken from: its own, or, counting pairs not
    // touching, the stiffest the contact can have (`k`, not below its `ks`).
    let ks_of = |ks: f64, k: f64| if every { k } else { ks };
    let lever = |s: usize| (sp.pos[s] - bd.pos[sp.body[s] as usize]).norm() + sp.radius[s];
    let step_k = |law: Option<&PairLaw>, r1: f64, r2: Option<f64>| {
        law.map_or(0.0, |l: &PairLaw| l.dt_stiffness(r1, r2))
    };
    // `turn`: a stiffness against the body's rotation alone (rolling spring, bond bending).
    let mut add = |s: usize, k: f64, candidate: f64, touching: bool, turn: f64| {
        let b = sp.body[s] as usize;
        let a2 = lever(s).powi(2);
        if touching || every {
            kt[b] += k;
            kr[b] += k * a2 + turn;
            count[b] += 1;
        }
        ft[b] = ft[b].max(candidate);
        fr[b] = fr[b].max(candidate * a2);
    };
    let m = &w.materials;
    for q in visit(&w.contacts, every) {
        let (i, j) = w.contacts.pairs[q];
        let (i, j) = (i as usize, j as usize);
        let law = m.law(sp.material[i], sp.material[j]);
        let candidate = step_k(law, sp.radius[i], Some(sp.radius[j]));
        let touching = w.contacts.touching(q);
        let h = &w.contacts.hist[q];
        let k = h.kn.max(h.ks).max(candidate);
        // The rolling spring turns the two bodies against each other.
        let turn = rolling(law, ks_of(h.ks, k), sp.radius[i], Some(sp.radius[j]));
        add(i, k, candidate, touching, turn);
        add(j, k, candidate, touching, turn);
    }
    for q in visit(&w.wall_contacts, every) {
        let (s, wl) = w.wall_contacts.pairs[q];
        let s = s as usize;
        let law = m.law(sp.material[s], w.walls[wl as usize].material);
        let candidate = step_k(law, sp.radius[s], None);
        let h = &w.wall_contacts.hist[q];
        let k = h.kn.max(h.ks).max(candidate);
        let turn = rolling(law, ks_of(h.ks, k), sp.radius[s], None);
        add(s, k, candidate, w.wall_contacts.touching(q), turn);
    }
    let p = &w.bonds.params;
    for (&(i, j), st) in w.bonds.pairs.iter().zip(&w.bonds.state) {
        if !st.intact {
            continue;
        }
        let sec = &st.section;
        let k = p.kn_bar.max(p.ks_bar) * sec.area;
        let bend = (p.kn_bar * sec.i).max(p.ks_bar * sec.j);
        for s in [i as usize, j as usize] {
            add(s, k, 0.0, true, bend);
        }
    }
    let mut best: Option<ContactStep> = None;
    for b in 0..nb {
        let (k, r) = (kt[b].max(ft[b]), kr[b].max(fr[b]));
        if k <= 0.0 || bd.mass[b] <= 0.0 {
            continue;
        }
        let t = (bd.mass[b] / k).sqrt();
        let i_min = bd.inertia[b].min();
        let t_rot = if r > 0.0 && i_min > 0.0 {
            (i_min / r).sqrt()
        } else {
            f64::INFINITY
        };
        let dt = t.min(t_rot);
        if best.is_none_or(|x| dt < x.dt) {
            best = Some(ContactStep {
                dt,
                body: b,
                contacts: count[b],
                members: bd.members[b].1,
                rotation: t_rot < t,
            });
        }
    }
    best
}

/// The pairs of `l` visited: its near pairs, or all of it.
fn visit(l: &PairList, near_only: bool) -> impl Iterator<Item = usize> + '_ {
    let (near, all): (&[u32], usize) = if near_only {
        (l.near_pairs(), 0)
    } else {
        (&[], l.len())
    };
    near.iter().map(|&q| q as usize).chain(0..all)
}

/// The rolling-resistance spring of a contact under `law` (0 without rolling resistance).
fn rolling(law: Option<&PairLaw>, ks: f64, r1: f64, r2: Option<f64>) -> f64 {
    match law {
        Some(l) if l.rolling.is_some() => {
            rolling_rrlinear::stiffness(ks, rolling_rrlinear::effective_radius(r1, r2))
        }
        _ => 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::engine::clump::{self, InertiaRule};
    use crate::engine::state::{BodySpec, State};
    use crate::engine::wall::{Wall, WallMotion, WallShape};
    use crate::engine::world::{MaterialTable, Params};
    use crate::engine::Vec3;
    use crate::physics::contact::{Damping, Normal, Tangential};

    const R: f64 = 0.5e-3;
    const KN: f64 = 1e4;
    const RHO: f64 = 2650.0;

    fn law(damping: Option<Damping>) -> PairLaw {
        PairLaw {
            normal: Normal::LinearFixed { kn: KN },
            tangential: Tangential::Coulomb {
                kappa: 1.5,
                mu: 0.5,
            },
            rolling: None,
            damping,
            cohesion: None,
        }
    }

    /// Bodies of the given member spheres (centres, radius R) after one force evaluation.
    fn world(bodies: &[Vec<Vec3>], walls: Vec<Wall>, damping: Option<Damping>) -> World {
        let mut state = State::default();
        for members in bodies {
            let spec = BodySpec {
                spheres: members.iter().map(|&c| (c, R)).collect(),
                material: 0,
                velocity: Vec3::zeros(),
                omega: Vec3::zeros(),
                blocked: 0,
            };
            let p = clump::mass_properties(&spec.spheres, RHO, InertiaRule::default());
            state.add_body(&spec, &p);
        }
        let materials = MaterialTable {
            names: vec!["grain".into()],
            density: vec![RHO],
            laws: vec![Some(law(damping))],
        };
        let params = Params {
            dt: 1e-7,
            gravity: Vec3::zeros(),
            damping: 0.0,
            skin: 0.2 * R,
            rotation: Default::default(),
        };
        let mut w = World::new(state, walls, materials, params);
        w.compute_forces();
        w
    }

    fn sphere_mass() -> f64 {
        RHO * 4.0 / 3.0 * std::f64::consts::PI * R.powi(3)
    }

    #[test]
    fn two_touching_spheres_turn_at_the_analytic_step() {
        // One contact of stiffness kn (ks = kn/1.5 is smaller) on each sphere; the lever of a
        // single sphere is its radius, so rotation sets the step: √(I/(kn·r²)) with
        // I = 0.4·m·r², i.e. √(0.4·m/kn), below the translation's √(m/kn).
        let w = world(
            &[
                vec![Vec3::zeros()],
                vec![Vec3::new(2.0 * R - 1e-6, 0.0, 0.0)],
            ],
            vec![],
            None,
        );
        let c = of_contacts(&w).expect("the two spheres touch");
        let expected = (0.4 * sphere_mass() / KN).sqrt();
        // Only the rounding of a few products and a square root separate the two.
        approx::assert_relative_eq!(c.dt, expected, max_relative = 1e-12);
        assert!(c.rotation);
        assert_eq!((c.contacts, c.members), (1, 1));
    }

    #[test]
    fn a_dashpot_shortens_the_step_as_the_bound_does() {
        // The law's time-step stiffness kn/f², f = √(1+β²) − β, is larger than kn and is taken.
        let beta = 0.3;
        let w = world(
            &[
                vec![Vec3::zeros()],
                vec![Vec3::new(2.0 * R - 1e-6, 0.0, 0.0)],
            ],
            vec![],
            Some(Damping::Viscous { ratio: beta }),
        );
        let f = (1.0 + beta * beta).sqrt() - beta;
        let expected = (0.4 * sphere_mass() / (KN / (f * f))).sqrt();
        // As above: a few roundings apart (the same formula evaluated in another order).
        approx::assert_relative_eq!(of_contacts(&w).unwrap().dt, expected, max_relative = 1e-12);
    }

    #[test]
    fn a_near_body_counts_its_stiffest_contact_and_a_far_one_nothing() {
        // Apart by half the skin: not touching, but candidates, so each is bounded by the one
        // contact it may make (the same step as touching).
        let near = world(
            &[
                vec![Vec3::zeros()],
                vec![Vec3::new(2.0 * R + 0.1 * R, 0.0, 0.0)],
            ],
            vec![],
            None,
        );
        let c = of_contacts(&near).expect("candidates bound the step");
        // A few roundings apart, as for the touching pair.
        approx::assert_relative_eq!(
            c.dt,
            (0.4 * sphere_mass() / KN).sqrt(),
            max_relative = 1e-12
        );
        assert_eq!(c.contacts, 0);
        let far = world(
            &[vec![Vec3::zeros()], vec![Vec3::new(10.0 * R, 0.0, 0.0)]],
            vec![],
            None,
        );
        assert_eq!(of_contacts(&far), None);
    }

    #[test]
    fn near_pairs_count_as_touching_and_the_contacts_only_the_stiffest_one() {
        // A sphere between two others, none touching. The near lists hold the pairs within
        // 0.2 × the skin (0.04·R) of touching. At gaps of 0.02·R both pairs are near: the middle
        // sphere counts both (2·kn), so its rotation step is √(0.4·m/(2·kn)); the contacts' rule
        // counts its stiffest single candidate (kn), √(0.4·m/kn). A far sphere adds nothing.
        let spheres = |gap: f64| {
            let d = 2.0 * R + gap;
            world(
                &[
                    vec![Vec3::new(-d, 0.0, 0.0)],
                    vec![Vec3::zeros()],
                    vec![Vec3::new(d, 0.0, 0.0)],
                    vec![Vec3::new(10.0 * R, 10.0 * R, 0.0)],
                ],
                vec![],
                None,
            )
        };
        let close = spheres(0.02 * R);
        let c = of_near(&close).expect("the near pairs bound the step");
        // A few roundings apart, as for the touching pair.
        approx::assert_relative_eq!(
            c.dt,
            (0.4 * sphere_mass() / (2.0 * KN)).sqrt(),
            max_relative = 1e-12
        );
        assert_eq!((c.body, c.contacts, c.rotation), (1, 2, true));
        let touching = of_contacts(&close).unwrap();
        approx::assert_relative_eq!(
            touching.dt,
            (0.4 * sphere_mass() / KN).sqrt(),
            max_relative = 1e-12
        );
        assert_eq!(touching.contacts, 0);
        // At gaps of 0.1·R neither pair is near, so none can touch before the near lists are
        // built again; the contacts' rule still counts the stiffest candidate.
        let apart = spheres(0.1 * R);
        assert_eq!(of_near(&apart), None);
        assert_eq!(of_contacts(&apart), Some(touching));
    }

    #[test]
    fn a_clump_with_one_contact_is_far_above_the_all_members_bound() {
        // A clump of 9 spheres in a row whose end member touches a plane: the bound counts all
        // 9 members as touching (9·kn), the contacts one. Translation √(M/kn), 3× the bound's
        // √(M/9kn); rotation √(I_min/(kn·a²)) with the end member's lever a = |x_8 − x_b| + r,
        // against the bound's Σ over the 9 members' levers (√(Σa²/a_8²) ≈ 2.0 here).
        let members: Vec<Vec3> = (0..9)
            .map(|k| Vec3::new(k as f64 * 1.5 * R, 0.0, 0.0))
            .collect();
        let x_end = members[8];
        let plane = Wall::new(
            "plane",
            WallShape::Plane {
                point: x_end + Vec3::new(R - 1e-6, 0.0, 0.0),
                normal: -Vec3::x(),
            },
            WallMotion::Fixed,
            0,
        );
        let w = world(&[members], vec![plane], None);
        let c = of_contacts(&w).unwrap();
        let b = &w.state.bodies;
        let lever = (x_end - b.pos[0]).norm() + R;
        let expected = (b.mass[0] / KN)
            .sqrt()
            .min((b.inertia[0].min() / (KN * lever * lever)).sqrt());
        // The same lever, mass and inertia as the function reads: roundings apart only.
        approx::assert_relative_eq!(c.dt, expected, max_relative = 1e-12);
        assert_eq!((c.contacts, c.members), (1, 9));
        // The bound's: every member touching with kn, each at its own lever.
        let all: f64 = w.state.spheres.pos[..9]
            .iter()
            .map(|x| KN * ((x - b.pos[0]).norm() + R).powi(2))
            .sum();
        let bound = (b.mass[0] / (9.0 * KN))
            .sqrt()
            .min((b.inertia[0].min() / all).sqrt());
        assert!(c.dt > 1.5 * bound, "{} against the bound's {bound}", c.dt);
    }
}
