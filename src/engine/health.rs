//! Blow-up detection: a run whose state has become meaningless (a NaN or an infinity, or a
//! sphere moving a sizeable fraction of its radius in one step) is stopped with a diagnosis
//! instead of running on and writing nonsense.
//!
//! The runaway test is scale-free: a sphere may move at most [`MAX_STEP_FRACTION`] of its radius
//! per step. A resolved contact needs many steps across an overlap that is itself a small
//! fraction of the radius, so a healthy run stays orders of magnitude below this (the mini
//! direct shear moves ~1e-4 of a radius per step at its fastest); a step above the critical
//! one, or spheres inserted deep inside each other, cross it within a few dozen steps.
//!
//! The diagnosis names the step, the body and sphere, the contact with the deepest overlap on
//! that sphere, and the likely cause: the time step against the body's own critical step
//! `√(m/kn)` (kn its contacts' sum, or its stiffest possible contact), or a deep overlap (inserted that way, or driven in by a
//! wall).

use super::world::World;

/// Largest displacement per step, as a fraction of the sphere's radius, of a healthy run.
pub const MAX_STEP_FRACTION: f64 = 0.1;

/// What went wrong, where, and why it probably did.
#[derive(Debug, Clone, PartialEq)]
pub struct BlowUp {
    pub step: u64,
    pub time: f64,
    pub body: usize,
    pub sphere: usize,
    /// "a NaN or infinite value" or "a runaway velocity".
    pub what: String,
    /// Displacement per step over the radius (NaN when not finite).
    pub step_fraction: f64,
    /// The deepest contact of the sphere: the other sphere (or wall name) and overlap / radius.
    pub contact: Option<(String, f64)>,
    pub cause: String,
}

impl std::fmt::Display for BlowUp {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the run blew up at step {} (t = {:.6e} s): {} on body {} (sphere {})",
            self.step, self.time, self.what, self.body, self.sphere
        )?;
        if self.step_fraction.is_finite() {
            write!(
                f,
                ", moving {:.3} of its radius per step (a healthy run stays below {MAX_STEP_FRACTION})",
                self.step_fraction
            )?;
        }
        if let Some((other, o)) = &self.contact {
            write!(
                f,
                "; deepest contact with {other}, overlap {o:.3} of the radius"
            )?;
        }
        write!(f, "; likely cause: {}", self.cause)
    }
}

/// Checks the state after a step; `Err` with a diagnosis when it has blown up.
pub fn check(w: &World) -> Result<(), BlowUp> {
    let sp = &w.state.spheres;
    let bd = &w.state.bodies;
    let dt = w.params.dt;
    let mut worst: Option<(usize, f64, bool)> = None;
    for s in 0..sp.len() {
        let b = sp.body[s] as usize;
        let finite = sp.pos[s].iter().all(|x| x.is_finite())
            && sp.vel[s].iter().all(|x| x.is_finite())
            && bd.omega[b].iter().all(|x| x.is_finite());
        if !finite {
            worst = Some((s, f64::NAN, false));
            break;
        }
        let r = sp.radius[s];
        let frac = (sp.vel[s].norm() + bd.omega[b].norm() * r) * dt / r;
        if frac > MAX_STEP_FRACTION && worst.is_none_or(|(_, f, _)| frac > f) {
            worst = Some((s, frac, true));
        }
    }
    let Some((s, frac, finite)) = worst else {
        return Ok(());
    };
    Err(diagnose(w, s, frac, finite))
}

fn diagnose(w: &World, s: usize, frac: f64, finite: bool) -> BlowUp {
    let sp = &w.state.spheres;
    let b = sp.body[s] as usize;
    let r = sp.radius[s];
    let first = w.state.bodies.members[b].0 as usize;
    let n = w.state.bodies.members[b].1 as usize;
    let of_body = |k: usize| k >= first && k < first + n;
    // The body's contacts: deepest overlap of sphere `s`, and Σkn over the whole body.
    let mut deepest: Option<(String, f64)> = None;
    // Σkn over the contacts touching now, and the stiffest single contact the body's candidate
    // neighbours would make (it may be bouncing, out of contact at this instant).
    let mut sum_kn = 0.0;
    let mut max_kn: f64 = 0.0;
    let m = &w.materials;
    for (k, &(i, j)) in w.contacts.pairs.iter().enumerate() {
        let (i, j) = (i as usize, j as usize);
        if !(of_body(i) || of_body(j)) {
            continue;
        }
        if w.contacts.touching(k) {
            sum_kn += w.contacts.hist[k].kn;
        }
        if let Some(law) = m.law(sp.material[i], sp.material[j]) {
            max_kn = max_kn.max(law.birth(sp.radius[i], Some(sp.radius[j])).kn);
        }
        if i == s || j == s {
            let o = i + j - s;
            let overlap = (sp.radius[i] + sp.radius[j] - (sp.pos[j] - sp.pos[i]).norm()) / r;
            if overlap > 0.0 && deepest.as_ref().is_none_or(|d| overlap > d.1) {
                deepest = Some((format!("sphere {o} (body {})", sp.body[o]), overlap));
            }
        }
    }
    for (k, &(i, wl)) in w.wall_contacts.pairs.iter().enumerate() {
        let i = i as usize;
        if !of_body(i) {
            continue;
        }
        if w.wall_contacts.touching(k) {
            sum_kn += w.wall_contacts.hist[k].kn;
        }
        if let Some(law) = m.law(sp.material[i], w.walls[wl as usize].material) {
            max_kn = max_kn.max(law.birth(sp.radius[i], None).kn);
        }
        if i == s {
            let wall = &w.walls[wl as usize];
            if let Some(g) = wall.geometry(&sp.pos[i], sp.radius[i], 0.0) {
                let overlap = g.overlap / r;
                if overlap > 0.0 && deepest.as_ref().is_none_or(|d| overlap > d.1) {
                    deepest = Some((format!("wall '{}'", wall.name), overlap));
                }
            }
        }
    }
    let mass = w.state.bodies.mass[b];
    let dt = w.params.dt;
    let k_crit = sum_kn.max(max_kn);
    let cause = if k_crit > 0.0 && dt > (mass / k_crit).sqrt() {
        format!(
            "the time step {dt:.3e} s is above this body's critical step √(m/kn) = {:.3e} s (m = {mass:.3e} kg, kn = {k_crit:.3e} N/m, the larger of its contacts' sum now and its stiffest possible contact); lower dt or dt_safety",
            (mass / k_crit).sqrt()
        )
    } else if let Some((_, o)) = deepest.as_ref().filter(|d| d.1 > 0.1) {
        // Resolved contacts overlap by a few per cent of the radius at most (the softest, rubber,
        // at 150 kPa); a tenth is abnormal, and by the time the speed is caught an insertion
        // overlap has already partly relaxed.
        format!(
            "an overlap of {o:.2} of the radius, far beyond what a linear contact resolves: bodies inserted inside each other or a wall driven into the packing; check the insertion (overlaps at step 0) and wall speeds"
        )
    } else if !finite {
        "a non-finite value without a deep overlap or a step above critical: check the inputs (a zero or negative size, mass or stiffness, a NaN in a load)".into()
    } else {
        "a velocity without a deep overlap or a step above critical now: check prescribed wall speeds, external loads, and overlaps at insertion (they push bodies apart within a few steps)".into()
    };
    BlowUp {
        step: w.step,
        time: w.time,
        body: b,
        sphere: s,
        what: if finite {
            "a runaway velocity".into()
        } else {
            "a NaN or infinite value".into()
        },
        step_fraction: frac,
        contact: deepest,
        cause,
    }
}
