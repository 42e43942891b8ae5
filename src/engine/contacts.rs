//! Contact lists. Each candidate pair of the Verlet list carries its contact history (the shear
//! spring lives here), so a contact persists across steps and across list rebuilds.

use super::Vec3;
use crate::physics::contact::History;

/// Makes room for `n` elements; when `v` must grow, it grows to `n + n/4`, so a list that grows
/// slowly (a packing still settling) reallocates once in a while rather than at every rebuild.
pub(crate) fn reserve_headroom<T>(v: &mut Vec<T>, n: usize) {
    if v.capacity() < n {
        v.reserve_exact(n + n / 4 - v.len());
    }
}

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
    /// Both lists are sorted, so this is a linear merge. `spare` is a buffer the old histories'
    /// storage is swapped into, so that in the steady state nothing is allocated.
    pub fn replace(&mut self, new_pairs: &[(u32, u32)], spare: &mut Vec<History>) {
        spare.clear();
        reserve_headroom(spare, new_pairs.len());
        let mut k = 0;
        for p in new_pairs {
            while k < self.pairs.len() && self.pairs[k] < *p {
                k += 1;
            }
            if k < self.pairs.len() && self.pairs[k] == *p {
                spare.push(self.hist[k]);
            } else {
                spare.push(History::default());
            }
        }
        std::mem::swap(&mut self.hist, spare);
        self.out.clear();
        reserve_headroom(&mut self.out, new_pairs.len());
        self.out.resize(new_pairs.len(), Contribution::default());
        self.pairs.clear();
        reserve_headroom(&mut self.pairs, new_pairs.len());
        self.pairs.extend_from_slice(new_pairs);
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
    /// Per sphere–sphere pair: [`pair_state::ACTIVE`] and [`pair_state::BONDED`], mirroring
    /// `hist[k].active` and `hist[k].bond.is_some()`, so the kernel can dismiss a pair that is not
    /// touching from the positions and this byte alone, without loading its 120-byte history
    /// (streaming the histories of all candidates was most of the kernel's memory traffic).
    /// Kept equal by whoever writes `active` or `bond`; [`SphereIndex::refresh_state`] rebuilds it.
    #[serde(default)]
    pub ss_state: Vec<u8>,
    /// Workspace of the counting sort.
    #[serde(skip)]
    fill: Vec<u32>,
}

/// Bits of [`SphereIndex::ss_state`].
pub mod pair_state {
    use crate::physics::contact::History;
    /// The history is active (the spheres were touching at the last step).
    pub const ACTIVE: u8 = 1;
    /// The pair is joined by an intact fibre bond (its contact may act at a gap or in tension).
    pub const BONDED: u8 = 2;

    /// The state byte of a history.
    #[inline]
    pub fn of(h: &History) -> u8 {
        (if h.active { ACTIVE } else { 0 }) | (if h.bond.is_some() { BONDED } else { 0 })
    }
}

/// Counting sort of the pair entries by sphere, keeping list order within each sphere.
fn index_of(
    n: usize,
    pairs: &[(u32, u32)],
    both: bool,
    start: &mut Vec<u32>,
    out: &mut Vec<u32>,
    fill: &mut Vec<u32>,
) {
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
    reserve_headroom(out, start[n] as usize);
    out.resize(start[n] as usize, 0);
    fill.clear();
    fill.extend_from_slice(&start[..n]);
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
        let fill = &mut self.fill;
        index_of(n, ss, true, &mut self.ss_start, &mut self.ss, fill);
        index_of(n, sw, false, &mut self.sw_start, &mut self.sw, fill);
        index_of(n, bonds, true, &mut self.bd_start, &mut self.bd, fill);
    }

    /// Sets the state bytes of the sphere–sphere pairs from their histories.
    pub fn refresh_state(&mut self, hist: &[History]) {
        self.ss_state.clear();
        reserve_headroom(&mut self.ss_state, hist.len());
        self.ss_state.extend(hist.iter().map(pair_state::of));
    }

    /// Sets the live flags from the output slots.
    pub fn refresh_live(&mut self, ss: &[Contribution], sw: &[Contribution]) {
        self.ss_live.clear();
        reserve_headroom(&mut self.ss_live, ss.len());
        self.ss_live.extend(ss.iter().map(|o| !o.is_empty()));
        self.sw_live.clear();
        reserve_headroom(&mut self.sw_live, sw.len());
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
