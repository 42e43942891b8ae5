//! The spheres that can receive a contribution between two near builds.
//!
//! A sphere gets a contribution only from a pair the kernels visit (the sphere and wall near
//! lists) or from a bond. The others keep the zero their sums start from: on bench scenario P
//! (the paper grains) 30,739 of 56,246 spheres, most of them inside their grains. Zeroing the
//! sums and adding a clump's members into its body's force and moment need then only the
//! touched spheres ([`super::world::World::sphere_forces`], `accumulate`).
//!
//! Bit for bit: a sum that starts from +0 and adds floating-point numbers is never −0 (`x + y`
//! rounds an exact zero to +0, and only `−0 + −0` is −0), and adding +0 to a number that is not
//! −0 leaves it unchanged. An untouched member adds `(x_s − X) × 0 + 0` to its body's moment,
//! each component `±0 + 0 = +0`, and `0` to its force: leaving it out changes no bit.

use super::state::Bodies;

/// The touched spheres of the current near lists and bonds (workspace of the world).
#[derive(Debug, Clone, Default)]
pub struct Touched {
    /// What they were found for: Verlet and near builds, spheres, bodies, bonds.
    tag: Option<Tag>,
    /// Touched spheres, ascending.
    pub spheres: Vec<u32>,
    /// The touched members of body `b`: `members[start[b]..start[b + 1]]`, ascending (none
    /// listed for a body of one sphere, whose sum is its sphere's).
    pub members: Vec<u32>,
    pub start: Vec<u32>,
    /// Fewer than half the spheres are touched: zeroing only them pays.
    pub sparse: bool,
    mark: Vec<bool>,
}

/// The state a [`Touched`] describes.
pub type Tag = (u64, u64, usize, usize, usize);

impl Touched {
    /// True when found for `tag`.
    pub fn is_for(&self, tag: Tag) -> bool {
        self.tag == Some(tag)
    }

    /// Finds the touched spheres: both spheres of every near sphere pair `ss[k]` (`k` in
    /// `ss_near`), the sphere of every near wall pair, both spheres of every bond.
    pub fn find(
        &mut self,
        tag: Tag,
        n: usize,
        bodies: &Bodies,
        (ss, ss_near): (&[(u32, u32)], &[u32]),
        (sw, sw_near): (&[(u32, u32)], &[u32]),
        bonds: &[(u32, u32)],
    ) {
        self.mark.clear();
        self.mark.resize(n, false);
        for &k in ss_near {
            let (i, j) = ss[k as usize];
            self.mark[i as usize] = true;
            self.mark[j as usize] = true;
        }
        for &k in sw_near {
            self.mark[sw[k as usize].0 as usize] = true;
        }
        for &(i, j) in bonds {
            self.mark[i as usize] = true;
            self.mark[j as usize] = true;
        }
        self.spheres.clear();
        self.spheres
            .extend((0..n as u32).filter(|&s| self.mark[s as usize]));
        self.members.clear();
        self.start.clear();
        self.start.push(0);
        for &(first, m) in &bodies.members {
            if m > 1 {
                self.members
                    .extend((first..first + m).filter(|&s| self.mark[s as usize]));
            }
            self.start.push(self.members.len() as u32);
        }
        self.sparse = 2 * self.spheres.len() < n;
        self.tag = Some(tag);
    }

    /// Heap bytes of its arrays.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.spheres[..])
            + size_of_val(&self.members[..])
            + size_of_val(&self.start[..])
            + size_of_val(&self.mark[..])
    }

    /// The touched members of body `b`.
    #[inline]
    pub fn of(&self, b: usize) -> &[u32] {
        &self.members[self.start[b] as usize..self.start[b + 1] as usize]
    }
}
