//! Sliding test: bisection on μ recovers the analytic threshold.

use sandrubber::scenario::sliding::{self, Options, Particle};

#[test]
fn sliding_block_sphere_recovers_tan_theta() {
    for angle in [20.0f64, 27.5] {
        let o = Options {
            angle_deg: angle,
            ..Default::default()
        };
        let mu = sliding::critical_mu(&o, &Particle::BlockedSphere { radius: 0.5e-3 })
            .expect("static at μ = 1");
        let want = angle.to_radians().tan();
        eprintln!("θ = {angle}°: critical μ {mu:.4}, tan θ = {want:.4}");
        // Bisection returns the upper end of a bracket of width ≤ tolerance; the movement
        // criterion misses slips with μ > tanθ − δ, δ = 1.5e-4 (see the module doc): so
        // tanθ − δ ≤ μ ≤ tanθ + tolerance.
        assert!(
            mu >= want - 2e-4 && mu - want <= o.tolerance,
            "μ {mu} vs tanθ {want}"
        );
    }
}

#[test]
fn irregular_grains_need_friction_of_the_order_of_tan_theta() {
    // A clump resists rolling, so its critical μ is close to tanθ (sliding) unless it tips; never
    // far below: a grain cannot stay on a slope with μ well under tanθ (it must slide).
    let o = Options::default();
    let want = o.angle_deg.to_radians().tan();
    let mut measured = 0;
    for shape in sliding::random_grains(4, 9) {
        if let Some(mu) = sliding::critical_mu(&o, &Particle::Clump(shape)) {
            eprintln!("grain: critical μ {mu:.4} (tan θ = {want:.4})");
            assert!(mu > want - 2.0 * o.tolerance, "μ {mu} below tanθ {want}");
            measured += 1;
        } else {
            eprintln!("grain rolls or tips even at μ = 1");
        }
    }
    assert!(
        measured >= 2,
        "flat grains should mostly stand on the slope at μ = 1"
    );
}

#[test]
fn a_fibre_lying_down_the_slope_slides_at_tan_theta() {
    // A straight fibre lies on 7 contacts and cannot roll: it slides when μ < tanθ, like a block.
    let o = Options {
        e_star: 1.1e6,
        kappa: 1.461,
        density: 1700.0,
        ..Default::default()
    };
    let mu = sliding::critical_mu(&o, &Particle::Fibre).expect("static at μ = 1");
    let want = o.angle_deg.to_radians().tan();
    eprintln!("fibre: critical μ {mu:.4}, tan θ {want:.4}");
    // As for the block (bisection tolerance above, detection threshold δ below), with δ larger
    // for the 4 mm fibre (the threshold is 1 % of its size): δ ≈ 1e-3.
    assert!(
        mu >= want - 1.5e-3 && mu - want <= o.tolerance,
        "μ {mu} vs {want}"
    );
}
