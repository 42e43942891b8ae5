//! The README's walk-through of adding an effect of one's own, done as written: one definition
//! (here in this file, as a user's program would; inside the crate it would be
//! `src/physics/effects/sand_friction.rs`) and one registry line; then one config line switches
//! it on. The effect scales the sand–sand friction coefficient.

use sandrubber::physics::contact::Tangential;
use sandrubber::physics::effects::{self, Effect, Model, Off};
use sandrubber::scenario::shear::config;

// --- the one file ---------------------------------------------------------------------------
fn apply(m: &mut Model, factor: f64) {
    let s = m.sand;
    m.for_pairs(
        move |a, b| a == s && b == s,
        |l| {
            let Tangential::Coulomb { kappa, mu } = l.tangential;
            l.tangential = Tangential::Coulomb {
                kappa,
                mu: mu * factor,
            };
        },
    );
}

pub static SAND_FRICTION: Effect = Effect {
    name: "sand_friction",
    parameter: "factor on the sand–sand friction coefficient",
    dim: None,
    range: (0.0, 3.0),
    default: 1.0,
    log_scale: false,
    off: Off::At(1.0),
    physics: "src/physics/contact/tangential_coulomb.rs",
    summary: "μ of sand–sand contacts times this factor",
    apply,
};
// ---------------------------------------------------------------------------------------------

#[test]
fn a_user_effect_is_one_definition_one_registry_line_and_one_config_line() {
    let text = "preset = \"mini\"\n[effects]\nsand_friction = 1.5\n";
    // Without the registry line the config line is refused, naming the field and the known effects.
    let e = config::from_str(text, "run.toml").unwrap_err().to_string();
    assert!(
        e.contains("effects.sand_friction") && e.contains("rolling_resistance"),
        "{e}"
    );
    // The one registry line.
    let registry: Vec<&'static Effect> = effects::builtin()
        .iter()
        .copied()
        .chain([&SAND_FRICTION])
        .collect();
    let cfg = config::from_str_with(text, "run.toml", &registry).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(cfg.active.len(), 1);
    assert_eq!(cfg.active[0].value, 1.5);
    // It changes exactly the sand–sand μ of the run's laws: Table 1's 0.55 becomes 0.825.
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mats = sandrubber::io::config::materials("table1", base).unwrap();
    let sand = mats.index("sand").unwrap();
    let wall = mats.index("wall").unwrap();
    let rubber = mats.index("rubber").unwrap();
    let (with, _) = sandrubber::scenario::shear::with_effects(&cfg, &mats, sand, wall);
    let mu = |m: &sandrubber::engine::world::MaterialTable, a, b| {
        let Tangential::Coulomb { mu, .. } = m.law(a, b).unwrap().tangential;
        mu
    };
    // 0.55 × 1.5 in floating point: exact to one rounding (1e-15).
    assert!((mu(&with, sand, sand) - 0.825).abs() < 1e-15);
    assert_eq!(mu(&with, sand, rubber), mu(&mats, sand, rubber));
    assert_eq!(mu(&with, sand, wall), mu(&mats, sand, wall));
    // Out of its range it is refused with the range in the message.
    let bad = "preset = \"mini\"\n[effects]\nsand_friction = 5\n";
    let e = config::from_str_with(bad, "run.toml", &registry)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("effects.sand_friction") && e.contains("[0, 3]"),
        "{e}"
    );
    // The printed catalog lists it.
    assert!(effects::table(&registry).contains("sand_friction"));
}

#[test]
fn every_builtin_effect_parses_its_default_and_changes_the_model() {
    let base = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mats = sandrubber::io::config::materials("table1", base).unwrap();
    let (sand, wall) = (mats.index("sand").unwrap(), mats.index("wall").unwrap());
    // A spheres specimen, so that the angularity effect (clumps at distance 100) changes it.
    let head = "preset = \"mini\"\n[specimen]\nvariant = \"spheres\"\n";
    let plain = config::from_str(head, "run.toml").unwrap();
    let (m0, b0) = sandrubber::scenario::shear::with_effects(&plain, &mats, sand, wall);
    for e in effects::builtin() {
        let text = format!("{head}[effects]\n{} = {}\n", e.name, e.default);
        config::from_str(&text, "run.toml").unwrap_or_else(|err| panic!("{err}"));
        // The middle of the range differs from the paper's model for every effect (a default may
        // equal it, e.g. λ̄ = 1).
        let mid = 0.5 * (e.range.0 + e.range.1);
        let text = format!("{head}[effects]\n{} = {mid}\n", e.name);
        let cfg = config::from_str(&text, "run.toml").unwrap_or_else(|err| panic!("{err}"));
        let (m, b) = sandrubber::scenario::shear::with_effects(&cfg, &mats, sand, wall);
        let g = cfg.with_grain_effects();
        let changed = m.laws != m0.laws
            || b != b0
            || g.specimen.variant != plain.specimen.variant
            || g.shapes.distance != plain.shapes.distance;
        assert!(changed, "{} at {mid} changes nothing", e.name);
    }
}
