//! The spheres that can receive a contribution between two near builds.
//!
//! A sphere gets a contribution only from a pair the kernels visit (the sphere and wall near
//! lists) or from a bond. The others keep the +0 their sums were last zeroed to: on bench
//! scenario P (the paper grains) 30,739 of 56,246 spheres, most of them inside their grains.
//! While the lists stay the same, zeroing the sums at the start of a step needs only the touched
//! spheres ([`super::world::World::sphere_forces`]); the first step of new lists zeroes all.

/// The touched spheres of the current near lists and bonds (workspace of the world).
#[derive(Debug, Clone, Default)]
pub struct Touched {
    /// What they were found for: Verlet and near builds, spheres, bonds.
    tag: Option<Tag>,
    /// Touched spheres, ascending.
    pub spheres: Vec<u32>,
    /// Fewer than half the spheres are touched: zeroing only them pays.
    pub sparse: bool,
    mark: Vec<bool>,
}

/// The state a [`Touched`] describes.
pub type Tag = (u64, u64, usize, usize);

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
        self.sparse = 2 * self.spheres.len() < n;
        self.tag = Some(tag);
    }

    /// Heap bytes of its arrays.
    pub fn bytes(&self) -> usize {
        use std::mem::size_of_val;
        size_of_val(&self.spheres[..]) + size_of_val(&self.mark[..])
    }
}
