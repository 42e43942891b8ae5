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

impl Contribution {
    /// True for a slot that adds nothing to the sums (no normal force and no force).
    #[inline]
    pub fn is_empty(&self) -> bool {
        self.fn_mag == 0.0 && self.force == Vec3::zeros()
    }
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

/// For every sphere, the entries of the pair lists it takes part in, in list order: the
/// per-sphere sums gather them (in parallel over spheres, each sum in the same order as a serial
/// pass over the lists would add them). Rebuilt with the lists (and saved in checkpoints with
/// them: the live flags follow the output slots, which are saved too).
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct SphereIndex {
    /// Sphere–sphere entries of sphere `s`: `ss[ss_start[s]..ss_start[s + 1]]`, each
    /// `2·k + role` (`k` the pair index, role 0 for the first sphere of the pair, 1 for the second).
    pub ss_start: Vec<u32>,
    pub ss: Vec<u32>,
    /// Sphere–wall entries (`k` only, the sphere is always first).
    pub sw_start: Vec<u32>,
    pub sw: Vec<u32>,
    /// Bond entries, `2·k + role` as for `ss`.
    pub bd_start: Vec<u32>,
    pub bd: Vec<u32>,
    /// Per sphere–sphere and sphere–wall pair: `!Contribution::is_empty()` of its output slot,
    /// kept equal by whoever writes the slot, so the sums skip empty slots without reading them.
    pub ss_live: Vec<bool>,
    pub sw_live: Vec<bool>,
}

/// Counting sort of the pair entries by sphere, keeping list order within each sphere.
fn index_of(n: usize, pairs: &[(u32, u32)], both: bool, start: &mut Vec<u32>, out: &mut Vec<u32>) {
    start.clear();
    start.resize(n + 1, 0);
    for &(i, j) in pairs {
        start[i as usize + 1] += 1;
        if both {
            start[j as usize + 1] += 1;
        }
    }
    for s in 0..n {
        start[s + 1] += start[s];
    }
    out.clear();
    out.resize(start[n] as usize, 0);
    let mut fill: Vec<u32> = start[..n].to_vec();
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let k = k as u32;
        let (i, j) = (i as usize, j as usize);
        out[fill[i] as usize] = if both { 2 * k } else { k };
        fill[i] += 1;
        if both {
            out[fill[j] as usize] = 2 * k + 1;
            fill[j] += 1;
        }
    }
}

impl SphereIndex {
    /// Rebuilds the index of `n` spheres over the three lists.
    pub fn rebuild(
        &mut self,
        n: usize,
        ss: &[(u32, u32)],
        sw: &[(u32, u32)],
        bonds: &[(u32, u32)],
    ) {
        index_of(n, ss, true, &mut self.ss_start, &mut self.ss);
        index_of(n, sw, false, &mut self.sw_start, &mut self.sw);
        index_of(n, bonds, true, &mut self.bd_start, &mut self.bd);
    }

    /// Sets the live flags from the output slots.
    pub fn refresh_live(&mut self, ss: &[Contribution], sw: &[Contribution]) {
        self.ss_live.clear();
        self.ss_live.extend(ss.iter().map(|o| !o.is_empty()));
        self.sw_live.clear();
        self.sw_live.extend(sw.iter().map(|o| !o.is_empty()));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The index lists, for every sphere, exactly the entries a serial pass over the lists
    /// meets for it, in that order.
    #[test]
    fn index_matches_a_serial_pass() {
        let ss = vec![(0, 1), (0, 3), (1, 2), (1, 3), (2, 3), (3, 4)];
        let sw = vec![(0, 0), (3, 1), (3, 2)];
        let bonds = vec![(1, 2), (2, 4)];
        let n = 5;
        let mut ix = SphereIndex::default();
        ix.rebuild(n, &ss, &sw, &bonds);
        for s in 0..n as u32 {
            let serial = |pairs: &[(u32, u32)], both: bool| -> Vec<u32> {
                let mut v = Vec::new();
                for (k, &(i, j)) in pairs.iter().enumerate() {
                    let k = k as u32;
                    if i == s {
                        v.push(if both { 2 * k } else { k });
                    }
                    if both && j == s {
                        v.push(2 * k + 1);
                    }
                }
                v
            };
            let got = |start: &[u32], e: &[u32]| {
                e[start[s as usize] as usize..start[s as usize + 1] as usize].to_vec()
            };
            assert_eq!(got(&ix.ss_start, &ix.ss), serial(&ss, true), "sphere {s}");
            assert_eq!(got(&ix.sw_start, &ix.sw), serial(&sw, false), "sphere {s}");
            assert_eq!(
                got(&ix.bd_start, &ix.bd),
                serial(&bonds, true),
                "sphere {s}"
            );
        }
    }
}
