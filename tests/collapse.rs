//! Column collapse: the angle of repose rises with friction.

use sandrubber::scenario::collapse::{self, Options};

#[test]
fn repose_angle_rises_with_friction() {
    let angle = |mu: f64| {
        collapse::run_collapse(&Options {
            mu,
            spheres: 500,
            seed: 3,
            column_radius: 3.5e-3,
        })
        .angle_deg
    };
    let (low, high) = std::thread::scope(|s| {
        let a = s.spawn(|| angle(0.1));
        let b = s.spawn(|| angle(0.5));
        (a.join().unwrap(), b.join().unwrap())
    });
    eprintln!("angle of repose: μ = 0.1 → {low:.1}°, μ = 0.5 → {high:.1}°");
    // Spheres without rolling resistance: friction is the only thing that holds a slope, so the
    // angle must rise clearly with μ; the fit scatter over seeds on a 500-sphere heap is a few
    // degrees, so ask for a rise of 5° at least.
    assert!(high > low + 5.0, "μ 0.1: {low}°, μ 0.5: {high}°");
    assert!(low > 0.0 && high < 60.0);
}
