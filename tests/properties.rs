//! Property tests: random contact pairs (spheres, clumps, walls, with and without rolling
//! resistance) obey the balance laws of a contact; random and mutated input files never crash
//! the readers (they return a value or an error, never a panic).

use proptest::prelude::*;
use sandrubber::engine::clump::{self, InertiaRule};
use sandrubber::engine::state::{BodySpec, State};
use sandrubber::engine::wall::{Wall, WallMotion, WallShape};
use sandrubber::engine::world::{MaterialTable, Params, World};
use sandrubber::engine::Vec3;
use sandrubber::physics::contact::rolling_rrlinear::Rolling;
use sandrubber::physics::contact::{Normal, PairLaw, Tangential};

fn vec3(r: f64) -> impl Strategy<Value = Vec3> {
    (-r..r, -r..r, -r..r).prop_map(|(x, y, z)| Vec3::new(x, y, z))
}

/// A law of the kinds the model uses, with random parameters.
fn law() -> impl Strategy<Value = PairLaw> {
    (
        1e5..1e9f64,
        1.0..2.0f64,
        0.0..1.0f64,
        prop::option::of(0.0..0.2f64),
    )
        .prop_map(|(e, kappa, mu, mu_r)| PairLaw {
            normal: Normal::Linear {
                e_star: e,
                rule: Default::default(),
            },
            tangential: Tangential::Coulomb { kappa, mu },
            rolling: mu_r.map(|mu_r| Rolling::Rrlinear { mu_r }),
            damping: None,
            cohesion: None,
        })
}

/// One body: a sphere or a clump of 2–4 spheres around `centre`.
fn body(centre: Vec3) -> impl Strategy<Value = Vec<(Vec3, f64)>> {
    prop::collection::vec((vec3(0.3e-3), 0.2e-3..0.6e-3f64), 1..=4)
        .prop_map(move |m| m.into_iter().map(|(o, r)| (centre + o, r)).collect())
}

fn world(
    a: Vec<(Vec3, f64)>,
    b: Vec<(Vec3, f64)>,
    vels: [Vec3; 4],
    law: PairLaw,
    wall: bool,
) -> World {
    let materials = MaterialTable {
        names: vec!["grain".into()],
        density: vec![2650.0],
        laws: vec![Some(law)],
    };
    let mut state = State::default();
    for (k, spheres) in [a, b].into_iter().enumerate() {
        let spec = BodySpec {
            spheres,
            material: 0,
            velocity: vels[2 * k],
            omega: vels[2 * k + 1] * 1e3,
            blocked: 0,
        };
        let p = clump::mass_properties(&spec.spheres, 2650.0, InertiaRule::default());
        state.add_body(&spec, &p);
    }
    let walls = if wall {
        vec![Wall::new(
            "floor",
            WallShape::Plane {
                point: Vec3::new(0.0, 0.0, -0.5e-3),
                normal: Vec3::z(),
            },
            WallMotion::Velocity(Vec3::new(0.01, 0.0, 0.0)),
            0,
        )]
    } else {
        Vec::new()
    };
    let params = Params {
        dt: 1e-8,
        gravity: Vec3::zeros(),
        damping: 0.0,
        skin: 0.1e-3,
        rotation: Default::default(),
    };
    World::new(state, walls, materials, params)
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 256, ..ProptestConfig::default() })]

    /// For every contact: no NaN; a repulsive normal force; the tangential force within the
    /// Coulomb limit; the two spheres receive opposite forces, and the moments balance about
    /// any point (the contact moments plus the moments of the forces sum to zero), so a pair of
    /// bodies exchanges no net momentum or angular momentum. Checked over 20 steps so the shear
    /// spring and the rolling spring have history.
    #[test]
    fn contacts_conserve_momentum_and_obey_coulomb(
        a in body(Vec3::zeros()),
        b in body(Vec3::new(0.6e-3, 0.1e-3, 0.0)),
        v0 in vec3(0.5), w0 in vec3(1.0), v1 in vec3(0.5), w1 in vec3(1.0),
        law in law(),
        wall in any::<bool>(),
    ) {
        let w = &mut world(a, b, [v0, w0, v1, w1], law, wall);
        let mu = match law.tangential { Tangential::Coulomb { mu, .. } => mu };
        for _ in 0..20 {
            w.compute_forces();
            let sp = &w.state.spheres;
            for (&(i, j), o) in w.contacts.pairs.iter().zip(&w.contacts.out) {
                let (i, j) = (i as usize, j as usize);
                prop_assert!(o.force.iter().chain(o.torque1.iter()).chain(o.torque2.iter()).all(|x| x.is_finite()));
                if o.fn_mag == 0.0 { continue; }
                prop_assert!(o.fn_mag > 0.0);
                let n = (sp.pos[j] - sp.pos[i]).normalize();
                // Force on sphere i is −(normal part) along n: repulsive.
                let f_n = -o.force.dot(&n);
                // The shear spring is turned into the new tangent plane to first order each
                // step; the remainder is a normal component of relative size ~Δθ², Δθ the turn
                // of the normal in one step (relative speed of the surfaces × dt / radius).
                // Three times that, plus round-off.
                let bd = &w.state.bodies;
                let (bi, bj) = (sp.body[i] as usize, sp.body[j] as usize);
                let v_rel = (sp.vel[j] - sp.vel[i]).norm()
                    + bd.omega[bi].norm() * sp.radius[i]
                    + bd.omega[bj].norm() * sp.radius[j];
                let turn = v_rel * w.params.dt / sp.radius[i].min(sp.radius[j]);
                let tol = (3.0 * turn * turn + 1e-12) * o.force.norm().max(1e-30);
                prop_assert!(f_n >= -tol, "attractive normal force {f_n}");
                let f_t = (o.force + n * f_n).norm();
                prop_assert!(f_t <= mu * f_n + tol, "tangential {f_t} above μ·Fn = {}", mu * f_n);
                // Moment balance about the origin: x_i × F + T1 + x_j × (−F) + T2 = 0.
                let total = sp.pos[i].cross(&o.force) + o.torque1 - sp.pos[j].cross(&o.force) + o.torque2;
                let scale = o.force.norm() * 1e-3 + o.torque1.norm() + o.torque2.norm();
                prop_assert!(total.norm() <= 1e-9 * scale.max(1e-30), "moment imbalance {}", total.norm());
            }
            for (&(s, _), o) in w.wall_contacts.pairs.iter().zip(&w.wall_contacts.out) {
                prop_assert!(o.force.iter().chain(o.torque1.iter()).all(|x| x.is_finite()));
                if o.fn_mag > 0.0 {
                    // A plane with normal +z pushes the sphere up.
                    prop_assert!(o.force.z >= -1e-9 * o.force.norm(), "wall pulls sphere {s}");
                }
            }
            // Momentum: the bodies' forces and the walls' reactions sum to zero.
            let bodies: Vec3 = w.state.bodies.force.iter().sum();
            let walls: Vec3 = w.walls.iter().map(|x| x.force).sum();
            let scale: f64 = w.state.bodies.force.iter().map(|f| f.norm()).sum::<f64>().max(1e-30);
            prop_assert!((bodies + walls).norm() <= 1e-12 * scale, "net force {}", (bodies + walls).norm());
            w.integrate();
        }
    }

    /// Arbitrary text never crashes the scenario reader or the shear-run reader.
    #[test]
    fn readers_never_panic_on_arbitrary_text(text in "\\PC{0,400}") {
        let _ = sandrubber::io::config::from_str(&text, "random.toml", std::path::Path::new("."));
        let _ = sandrubber::scenario::shear::config::from_str(&text, "random.toml");
    }

    /// Valid scenario files with one line deleted, duplicated or with a character changed never
    /// crash the reader: mutations near valid input reach deep into the validation.
    #[test]
    fn readers_never_panic_on_mutated_files(
        which in 0usize..2, line in 0usize..60, op in 0u8..3, ch in any::<char>(), col in 0usize..40,
    ) {
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let text = std::fs::read_to_string(root.join(["scenarios/deposit.toml", "scenarios/shear_mini.toml"][which])).unwrap();
        let mut lines: Vec<String> = text.lines().map(String::from).collect();
        let l = line % lines.len();
        match op {
            0 => { lines.remove(l); }
            1 => { let d = lines[l].clone(); lines.insert(l, d); }
            _ => {
                let mut cs: Vec<char> = lines[l].chars().collect();
                if !cs.is_empty() { let c = col % cs.len(); cs[c] = ch; }
                lines[l] = cs.into_iter().collect();
            }
        }
        let mutated = lines.join("\n");
        if which == 0 {
            let _ = sandrubber::io::config::from_str(&mutated, "mutated.toml", &root.join("scenarios"));
        } else {
            let _ = sandrubber::scenario::shear::config::from_str(&mutated, "mutated.toml");
        }
    }

    /// Arbitrary bytes, and a valid binary STL with bytes changed or cut, never crash the STL
    /// reader.
    #[test]
    fn stl_reader_never_panics(
        bytes in prop::collection::vec(any::<u8>(), 0..600),
        cut in 0usize..2000, flips in prop::collection::vec((0usize..2000, any::<u8>()), 0..8),
    ) {
        let _ = sandrubber::shape::stl::parse_stl(&bytes, "random.stl");
        let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
        let mut good = std::fs::read(root.join("shapes/grain_1.stl")).unwrap();
        for (k, b) in flips {
            let n = good.len();
            good[k % n] = b;
        }
        good.truncate(cut.max(1) * good.len() / 2000);
        let _ = sandrubber::shape::stl::parse_stl(&good, "mutated.stl");
    }
}
