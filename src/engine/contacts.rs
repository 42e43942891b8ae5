//! Contact lists. Each candidate pair of the Verlet list carries its contact history (the shear
//! spring lives here), so a contact persists across steps and across list rebuilds.

use super::Vec3;
use crate::physics::contact::History;

/// What one contact contributes this step (zero when not touching).
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct Contribution {
    /// Force on the first sphere (the second gets the opposite).
    pub force: Vec3,
    /// Moment on the first sphere about its centre.
    pub torque1: Vec3,
    /// Moment on the second sphere (or the wall, about its reference point) .
    pub torque2: Vec3,
    /// Contact point.
    pub point: Vec3,
    /// Normal force magnitude.
    pub fn_mag: f64,
    /// Elastic energy in the springs.
    pub energy: f64,
}

/// Candidate pairs with their histories and this step's contributions, sorted by `(a, b)`.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct PairList {
    /// Sphere–sphere: `(i, j)` sphere indices, `i < j`. Sphere–wall: `(sphere, wall)`.
    pub pairs: Vec<(u32, u32)>,
    pub hist: Vec<History>,
    pub out: Vec<Contribution>,
}

impl PairList {
    pub fn len(&self) -> usize {
        self.pairs.len()
    }
    pub fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Replaces the candidate list, carrying over the history of pairs present in both.
    /// Both lists are sorted, so this is a linear merge.
    pub fn replace(&mut self, new_pairs: Vec<(u32, u32)>) {
        let mut hist = Vec::with_capacity(new_pairs.len());
        let mut k = 0;
        for p in &new_pairs {
            while k < self.pairs.len() && self.pairs[k] < *p {
                k += 1;
            }
            if k < self.pairs.len() && self.pairs[k] == *p {
                hist.push(self.hist[k]);
            } else {
                hist.push(History::default());
            }
        }
        self.out.clear();
        self.out.resize(new_pairs.len(), Contribution::default());
        self.pairs = new_pairs;
        self.hist = hist;
    }

    /// Number of pairs in contact.
    pub fn active(&self) -> usize {
        self.hist.iter().filter(|h| h.active).count()
    }
}
