//! Contact lists. Each candidate pair of the Verlet list carries its contact history (the shear
//! spring lives here), so a contact persists across steps and across list rebuilds.

use super::{grain, Vec3};
use crate::physics::bond::parallel_bond::LinearPart;
use crate::physics::contact::{History, Springs};

/// What one contact contributes this step (zero when not touching).
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct Contribution {
    /// Force on the first sphere (the second gets the opposite).
    pub force: Vec3,
    /// Moment on the first sphere about its centre.
    pub torque1: Vec3,
    /// Moment on the second sphere (or the wall, about its reference point) .
    pub torque2: Vec3,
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

/// The hot part of a pair's state: what the contact kernels read for every candidate, touching
/// or not. That is whether the pair touched at the last step and, for two bonded spheres, the
/// gate `sphere_sphere` applies before its distance test (the reference overlap and
/// [`LinearPart`], what [`LinearPart::contact_terms`] takes). The [`History`] (stiffnesses,
/// shear spring, normal) and the rolling moment are read only while the pair touches or was
/// touching. The gate is the one place these three are kept.
///
/// Why apart: on the settled packing of bench scenario A (20,000 spheres) there are 8.2
/// candidates per sphere and 83 % of them do not touch; for those the kernel needs 2 fields of
/// what was then a 120 B history, yet reading them from one array of histories streamed all of it
/// through the caches (19.8 MB a step on A), and perf showed the kernel limited by that stream.
/// A gate is 16 B, four to a cache line (2.6 MB a step on A; the bench's traffic model for the
/// kernel went from 1,527 to 794 B per sphere-step). Measured with `sandrubber bench --baseline`
/// against the one array (this layout / that one, medians of side-by-side repetitions on a
/// shared 2-core host whose repetitions spread 0.6–1.6×): scenario A on 1 thread, kernel 1.08×,
/// 1.15× and 1.13× in three runs of 7 repetitions (faster in all 21), full step 1.01×, 1.15×
/// and 1.11× (1.04× over the 21 pooled); A on 2 threads, kernel 1.85×, full step 0.98×;
/// scenario D, kernel 1.15× (1 thread) and 1.02× (2 threads), full step 1.03× and 0.98×. The
/// kernel is half of A's step and a third of D's: the step gains a few % on A on 1 thread, and
/// no gain of the step was measurable on 2 threads or on D. The split needs the prefetch of
/// [`PairList::evaluate`]: without it the kernel was slower than with the one array.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gate {
    /// Overlap of the two spheres when they were bonded (0 when `part` is `None`).
    pub reference: f64,
    /// How the linear contact acts between the two bonded spheres; `None` for ordinary pairs.
    pub part: Option<LinearPart>,
    /// True while the pair touches.
    pub active: bool,
}

const _: () = assert!(std::mem::size_of::<Gate>() == 16);

impl Gate {
    /// The pair does not touch this step: clears `active` (a pair that did not touch before
    /// is left alone, so far candidates cost no store).
    #[inline]
    pub fn leave(&mut self) {
        if self.active {
            self.active = false;
        }
    }
}

/// Candidate pairs with their histories and this step's contributions, sorted by `(a, b)`.
///
/// A pair's state is held in three arrays: its hot part [`Gate`] in `gate` (whether it touches,
/// its bond), read for every candidate at every step; its [`History`] in `hist`, which the
/// kernels read and write only for pairs that touch or were touching; and its rolling moment in
/// `rolling`, read only by a law with rolling resistance. Whether a pair touches is
/// [`Self::touching`]; bonds are set through [`Self::set_bond`].
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct PairList {
    /// Sphere–sphere: `(i, j)` sphere indices, `i < j`. Sphere–wall: `(sphere, wall)`.
    pub pairs: Vec<(u32, u32)>,
    /// Whether pair `k` touches and its bond (see [`Gate`]).
    gate: Vec<Gate>,
    pub hist: Vec<History>,
    /// Rolling moment of pair `k`, acting on its second sphere (zero unless its law has
    /// rolling resistance).
    pub rolling: Vec<Vec3>,
    pub out: Vec<Contribution>,
    /// The near list: indices of the pairs that may touch before it is built again, ascending
    /// (see [`Self::build_near`]); the kernels visit only these. Workspace, rebuilt after a
    /// checkpoint is read.
    #[serde(skip)]
    near: Vec<u32>,
    /// The near list describes the current pairs and gates.
    #[serde(skip)]
    near_ok: bool,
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
        let mut gate = Vec::with_capacity(new_pairs.len());
        let mut hist = Vec::with_capacity(new_pairs.len());
        let mut rolling = Vec::with_capacity(new_pairs.len());
        let mut k = 0;
        for p in &new_pairs {
            while k < self.pairs.len() && self.pairs[k] < *p {
                k += 1;
            }
            if k < self.pairs.len() && self.pairs[k] == *p {
                gate.push(self.gate[k]);
                hist.push(self.hist[k]);
                rolling.push(self.rolling[k]);
            } else {
                gate.push(Gate::default());
                hist.push(History::default());
                rolling.push(Vec3::zeros());
            }
        }
        self.out.clear();
        self.out.resize(new_pairs.len(), Contribution::default());
        self.pairs = new_pairs;
        self.gate = gate;
        self.hist = hist;
        self.rolling = rolling;
        self.near_ok = false;
    }

    /// Number of pairs in contact.
    pub fn active(&self) -> usize {
        self.gate.iter().filter(|g| g.active).count()
    }

    /// True while pair `k` touches.
    #[inline]
    pub fn touching(&self, k: usize) -> bool {
        self.gate[k].active
    }

    /// Sets the bond of pair `k` (`None` for an ordinary pair) in its gate.
    pub fn set_bond(&mut self, k: usize, bond: Option<(f64, LinearPart)>) {
        // A bonded pair may be in tension at any distance: it must be in the near list.
        if bond.is_some() {
            self.near_ok = false;
        }
        let g = &mut self.gate[k];
        (g.reference, g.part) = match bond {
            Some((r, p)) => (r, Some(p)),
            None => (0.0, None),
        };
    }

    /// Builds the near list: every pair that touches now or is bonded, and every pair for which
    /// `may_touch(pair)` (a test that no pair left out can touch before the displacements that
    /// call for the next build; `|_| true` keeps every pair).
    ///
    /// Why: the Verlet list keeps every pair within the skin, which must be wide for the list to
    /// last; most of its pairs are far from touching. On the settled packing of bench scenario A
    /// the skin of 0.5 mm gives 8.23 candidates per sphere, of which 1.39 touch and 2.86 lie
    /// within 0.1 mm. A pair left out of the near list neither touches nor touched, so the
    /// kernel would have returned nothing for it and written nothing (its slot is empty, its
    /// gate inactive): visiting only the near list gives the same contributions, the same
    /// states and the same sums, in the same order, bit for bit.
    pub(super) fn build_near(&mut self, may_touch: impl Fn((u32, u32)) -> bool) {
        self.near.clear();
        for (k, (g, &p)) in self.gate.iter().zip(&self.pairs).enumerate() {
            if g.active || g.part.is_some() || may_touch(p) {
                self.near.push(k as u32);
            }
        }
        self.near_ok = true;
    }

    /// True when the near list describes the current pairs.
    pub fn near_ok(&self) -> bool {
        self.near_ok
            && self
                .near
                .last()
                .is_none_or(|&k| (k as usize) < self.pairs.len())
    }

    /// The near list: indices of the pairs that may touch before it is built again, ascending.
    pub fn near_pairs(&self) -> &[u32] {
        &self.near
    }

    /// Pairs in the near list.
    pub fn near_len(&self) -> usize {
        self.near.len()
    }

    /// Runs a contact kernel over every pair of the near list (built by [`Self::build_near`]),
    /// in parallel: `kernel(pair, gate, springs)` returns the pair's contribution when it
    /// touches, else `None` (it must then leave the history alone unless `gate.active`, and
    /// clear `active` in both). Each task writes only its own entries: the output slot and its
    /// live flag (`live[k]`, see [`SphereIndex`]). The pairs left out of the near list neither
    /// touch nor touched: their kernel would return `None` and write nothing.
    ///
    /// A candidate that neither touches nor touched costs the read of its pair and its gate.
    /// The histories and output slots of the pairs that touched at the last step are fetched
    /// into the cache [`AHEAD`] pairs before they are reached: they are one pair in six on
    /// scenario A, ~700 B apart, and the hardware prefetch that brought them in while the whole
    /// history array was streamed no longer does. Without this, the split layout's kernel was
    /// 0.87× the one array's (median of 5 side-by-side repetitions; 0.89× over 3 with the two
    /// builds' order swapped), and perf put 28 % and 10 % of the kernel's samples on the first
    /// loads of a touching pair's history in `contact::update_for` (cache misses); with it, 5 % and
    /// 3 %. Which pairs touch depends only on the pair, so splitting the list and prefetching
    /// change no result.
    pub(super) fn evaluate<const WIDE: bool, K: Kernel>(&mut self, live: &mut [bool], kernel: K) {
        assert!(self.near_ok(), "the near list is not built for these pairs");
        let PairList {
            pairs,
            gate,
            hist,
            rolling,
            out,
            ..
        } = self;
        let len = pairs.len();
        assert!(
            gate.len() == len
                && hist.len() == len
                && rolling.len() == len
                && out.len() == len
                && live.len() == len,
            "pair list arrays of unequal lengths"
        );
        in_halves::<WIDE, _>(
            Run {
                pairs,
                gate,
                hist,
                rolling,
                out,
                live,
                near: &self.near,
                base: 0,
            },
            &kernel,
        );
    }

    /// As [`Self::evaluate`], with the sums made in the kernel: the list is cut into the runs
    /// of the blocks (one per thread, each the pairs whose first sphere lies in one block of
    /// spheres), every run is evaluated in list order on one thread, and each non-empty
    /// contribution goes to `sink` with that block's [`Sums`] as it is made; `work[b]` gets
    /// block b's kernel work ([`Blocks::work`]) added. Same kernel, same outputs and live flags
    /// as [`Self::evaluate`]. `runs` is [`Blocks::ss_runs`] or [`Blocks::sw_runs`], whichever
    /// this list is.
    pub(super) fn evaluate_blocks<const WIDE: bool, K: Kernel, S>(
        &mut self,
        live: &mut [bool],
        runs: BlockRuns,
        sums: Sums,
        work: &mut [u64],
        kernel: K,
        sink: S,
    ) where
        S: Fn(&mut Sums, (u32, u32), &Contribution) + Sync,
    {
        assert!(self.near_ok(), "the near list is not built for these pairs");
        let len = self.pairs.len();
        let BlockRuns { sphere_at, pair_at } = runs;
        assert!(
            self.gate.len() == len
                && self.hist.len() == len
                && self.rolling.len() == len
                && self.out.len() == len
                && live.len() == len
                && pair_at.first() == Some(&0)
                && pair_at.last() == Some(&len)
                && pair_at.len() == sphere_at.len()
                && sums.force.len() == *sphere_at.last().unwrap_or(&0) as usize
                && work.len() + 1 == sphere_at.len()
                && sums.spills.len() == work.len(),
            "pair list arrays, blocks and sums of unequal lengths"
        );
        in_blocks::<WIDE, _, _>(
            Run {
                pairs: &self.pairs,
                gate: &mut self.gate,
                hist: &mut self.hist,
                rolling: &mut self.rolling,
                out: &mut self.out,
                live,
                near: &self.near,
                base: 0,
            },
            pair_at,
            sphere_at,
            sums,
            work,
            &kernel,
            &sink,
        );
    }

    /// The hot parts of the histories, `gates()[k]` for pair `k`.
    pub fn gates(&self) -> &[Gate] {
        &self.gate
    }
}

/// One run of consecutive pairs of a list, with their gates, histories, rolling moments, outputs
/// and live flags,
/// and the part of the near list that falls in it (list indices; `base` is the list index of
/// the run's first pair).
pub(super) struct Run<'a> {
    pub pairs: &'a [(u32, u32)],
    pub gate: &'a mut [Gate],
    pub hist: &'a mut [History],
    pub rolling: &'a mut [Vec3],
    pub out: &'a mut [Contribution],
    pub live: &'a mut [bool],
    pub near: &'a [u32],
    pub base: usize,
}

/// What [`PairList::evaluate`] and [`PairList::evaluate_blocks`] run over one run of pairs: the
/// loop over its near pairs in list order, which hands each non-empty contribution to `sink` as
/// it is made and returns how many pairs touch. A closure `kernel(pair, gate, springs)` (see
/// [`PairList::evaluate`]) is a kernel through [`run`], pair after pair; the plain sphere law
/// has its own loop, four touching pairs at a time ([`super::lanes`]).
pub(super) trait Kernel: Sync {
    /// With `WIDE`, the loop compiled for AVX ([`super::wide`]), which only a processor with AVX
    /// may ask for (asserted).
    fn run<const WIDE: bool, S: FnMut((u32, u32), &Contribution)>(&self, r: Run, sink: S) -> u64;
}

/// A closure `kernel(pair, gate, springs)` as a [`Kernel`] (the bound makes the compiler give
/// the closure the signature for every lifetime, which a bare `K: Kernel` does not ask for).
#[inline(always)]
pub(super) fn pairwise<F>(kernel: F) -> F
where
    F: Fn((u32, u32), &mut Gate, Springs) -> Option<Contribution> + Sync,
{
    kernel
}

impl<F> Kernel for F
where
    F: Fn((u32, u32), &mut Gate, Springs) -> Option<Contribution> + Sync,
{
    #[inline(always)]
    fn run<const WIDE: bool, S: FnMut((u32, u32), &Contribution)>(&self, r: Run, sink: S) -> u64 {
        run::<WIDE, _, _>(r, self, sink)
    }
}

impl<'a> Run<'a> {
    /// The run with every array cut to its pairs' length (so that the loops index them without
    /// bounds checks beyond the first).
    #[inline(always)]
    pub fn trimmed(self) -> Self {
        let n = self.pairs.len();
        Run {
            pairs: self.pairs,
            gate: &mut self.gate[..n],
            hist: &mut self.hist[..n],
            rolling: &mut self.rolling[..n],
            out: &mut self.out[..n],
            live: &mut self.live[..n],
            near: self.near,
            base: self.base,
        }
    }

    fn split_at(self, k: usize) -> (Run<'a>, Run<'a>) {
        let (p0, p1) = self.pairs.split_at(k);
        let (g0, g1) = self.gate.split_at_mut(k);
        let (h0, h1) = self.hist.split_at_mut(k);
        let (r0, r1) = self.rolling.split_at_mut(k);
        let (o0, o1) = self.out.split_at_mut(k);
        let (l0, l1) = self.live.split_at_mut(k);
        let m = self.near.partition_point(|&q| (q as usize) < self.base + k);
        let (n0, n1) = self.near.split_at(m);
        (
            Run {
                pairs: p0,
                gate: g0,
                hist: h0,
                rolling: r0,
                out: o0,
                live: l0,
                near: n0,
                base: self.base,
            },
            Run {
                pairs: p1,
                gate: g1,
                hist: h1,
                rolling: r1,
                out: o1,
                live: l1,
                near: n1,
                base: self.base + k,
            },
        )
    }
}

/// [`PairList::evaluate`]: halves the run at the middle of its near pairs until at most
/// [`grain::PAIRS`] are left, the halves on two threads (`rayon::join`), then runs the kernel.
fn in_halves<const WIDE: bool, K: Kernel>(r: Run, kernel: &K) {
    if r.near.len() <= grain::PAIRS {
        kernel.run::<WIDE, _>(r, |_, _| {});
        return;
    }
    let cut = r.near[r.near.len() / 2] as usize - r.base;
    let (r0, r1) = r.split_at(cut);
    rayon::join(
        || in_halves::<WIDE, _>(r0, kernel),
        || in_halves::<WIDE, _>(r1, kernel),
    );
}

/// [`PairList::evaluate_blocks`]: halves the blocks until one is left, the halves on two
/// threads (`rayon::join`, so no allocation), then runs the kernel over the block's pairs.
fn in_blocks<const WIDE: bool, K: Kernel, S>(
    run_: Run,
    pair_at: &[usize],
    sphere_at: &[u32],
    sums: Sums,
    work: &mut [u64],
    kernel: &K,
    sink: &S,
) where
    S: Fn(&mut Sums, (u32, u32), &Contribution) + Sync,
{
    let nb = pair_at.len() - 1;
    if nb <= 1 {
        let mut sums = sums;
        let visited = run_.near.len() as u64;
        let touching = kernel.run::<WIDE, _>(run_, |p, c| sink(&mut sums, p, c));
        work[0] += Blocks::work(visited, touching);
        return;
    }
    let mid = nb / 2;
    let (r0, r1) = run_.split_at(pair_at[mid] - pair_at[0]);
    let (s0, s1) = sums.split_at((sphere_at[mid] - sphere_at[0]) as usize, mid);
    let (w0, w1) = work.split_at_mut(mid);
    rayon::join(
        || {
            in_blocks::<WIDE, _, _>(
                r0,
                &pair_at[..=mid],
                &sphere_at[..=mid],
                s0,
                w0,
                kernel,
                sink,
            )
        },
        || in_blocks::<WIDE, _, _>(r1, &pair_at[mid..], &sphere_at[mid..], s1, w1, kernel, sink),
    );
}

/// A contribution to a boundary sphere (see [`Blocks`]), kept by the block whose kernel made it
/// so that it is added to the sphere's sum later, in list order (see [`Sums::add`]).
#[derive(Debug, Clone, Copy)]
pub struct Spilled {
    pub sphere: u32,
    pub force: Vec3,
    pub torque: Vec3,
}

/// The force and torque sums of the block of spheres `lo..lo + force.len()`, which one
/// thread's run of pairs adds to (see [`Blocks`]), and the contributions its run makes to
/// boundary spheres, kept in `spills[0]` (one entry of `spills` per block this holds).
pub(super) struct Sums<'a> {
    pub lo: usize,
    pub force: &'a mut [Vec3],
    pub torque: &'a mut [Vec3],
    /// [`Blocks::boundary`] of all spheres.
    pub boundary: &'a [bool],
    pub spills: &'a mut [Vec<Spilled>],
}

impl<'a> Sums<'a> {
    /// The first `k` spheres and `b` blocks, and the rest.
    fn split_at(self, k: usize, b: usize) -> (Sums<'a>, Sums<'a>) {
        let (f0, f1) = self.force.split_at_mut(k);
        let (t0, t1) = self.torque.split_at_mut(k);
        let (s0, s1) = self.spills.split_at_mut(b);
        (
            Sums {
                lo: self.lo,
                force: f0,
                torque: t0,
                boundary: self.boundary,
                spills: s0,
            },
            Sums {
                lo: self.lo + k,
                force: f1,
                torque: t1,
                boundary: self.boundary,
                spills: s1,
            },
        )
    }

    /// Adds `f` and `t` to sphere `s` if this block sums it (it lies in the block and is not
    /// a boundary sphere); keeps them in this block's spills if `s` is a boundary sphere.
    ///
    /// A boundary sphere gets contributions from several blocks' runs: its sum must add them
    /// in list order, which is block order and, within a block, the order its kernel makes
    /// them (sphere pairs first, then walls, which are in the sphere's own block). Applying
    /// the blocks' spills one block after the other ([`Blocks`]) adds them in that order, as
    /// the gather from the output slots did, bit for bit, without reading the slots back.
    #[inline(always)]
    pub fn add(&mut self, s: usize, f: Vec3, t: &Vec3) {
        if self.boundary[s] {
            // One buffer per block: `PairList::evaluate_blocks` checks there are as many as
            // blocks, and a leaf of `in_blocks` holds one block.
            self.spills[0].push(Spilled {
                sphere: s as u32,
                force: f,
                torque: *t,
            });
            return;
        }
        if let Some(k) = s.checked_sub(self.lo) {
            if k < self.force.len() {
                self.force[k] += f;
                self.torque[k] += t;
            }
        }
    }
}

/// Blocks of consecutive spheres, one per thread, for the sums made in the kernels.
///
/// A sphere's sum must add its contributions in list order (that makes the result the same
/// for every thread count). The pairs are sorted by their first sphere, so the pairs whose
/// first sphere lies in one block are a run of the list, and a sphere gets contributions only
/// from its own block's run and from earlier ones (the first sphere of a pair is the smaller
/// index). A sphere none of whose candidate pairs starts in an earlier block gets all of them
/// from its own run, in list order: that block's thread adds them as they are made. The others,
/// the *boundary* spheres, get theirs from several runs: each block keeps the contributions its
/// run makes to them, in the order made ([`Spilled`], [`Sums::add`]), and the blocks' spills are
/// added after the kernels, block after block, which is list order. With one thread there is
/// one block and no boundary sphere.
#[derive(Debug, Clone, Default)]
pub struct Blocks {
    /// The thread count planned for; 0 when not planned for the current lists.
    pub threads: usize,
    /// Block `b` holds spheres `sphere_at[b]..sphere_at[b + 1]`.
    pub sphere_at: Vec<u32>,
    /// Block `b`'s run of the sphere–sphere list: `ss_at[b]..ss_at[b + 1]`.
    pub ss_at: Vec<usize>,
    /// Block `b`'s run of the sphere–wall list (whose pairs start with the sphere).
    pub sw_at: Vec<usize>,
    /// Per sphere: some sphere–sphere candidate of it starts in an earlier block.
    pub boundary: Vec<bool>,
    /// The boundary spheres, ascending.
    pub boundary_list: Vec<u32>,
    /// Per block: the most contributions its runs can make to boundary spheres (one per
    /// candidate pair and boundary sphere in it), the room its spills are given so that no
    /// step allocates.
    pub spill_room: Vec<usize>,
    /// Block `b`'s kernel work ([`Self::work`]) when planned: the work of its pairs as the
    /// gates stood then (0 for a single block, never planned again for drift).
    pub planned: Vec<u64>,
}

/// The runs of one list that the blocks cut: block `b` holds spheres
/// `sphere_at[b]..sphere_at[b + 1]` and the list's pairs `pair_at[b]..pair_at[b + 1]`.
#[derive(Clone, Copy)]
pub(super) struct BlockRuns<'a> {
    pub sphere_at: &'a [u32],
    pub pair_at: &'a [usize],
}

impl Blocks {
    /// The runs of the sphere–sphere list.
    pub(super) fn ss_runs(&self) -> BlockRuns<'_> {
        BlockRuns {
            sphere_at: &self.sphere_at,
            pair_at: &self.ss_at,
        }
    }

    /// The runs of the sphere–wall list.
    pub(super) fn sw_runs(&self) -> BlockRuns<'_> {
        BlockRuns {
            sphere_at: &self.sphere_at,
            pair_at: &self.sw_at,
        }
    }

    /// Plans these blocks for `threads` threads over `n` spheres, cut where each holds about
    /// the same kernel work, counted as [`Self::work`] over the pairs the kernels visit (the
    /// near lists when built, else every candidate) of the sphere–sphere list `ss` and the
    /// sphere–wall list `sw`. A block gets at least [`grain::PAIRS`] candidate pairs
    /// (sphere–sphere and sphere–wall): below that one block is planned and the kernels run on
    /// the calling thread. Handing a few dozen pairs to another thread every step costs more
    /// than the pairs (a clump on a plane, 30,000 steps: 0.06 s of work on one thread, 3 s
    /// with two blocks, nearly all of it waking and parking threads). The sums do not depend
    /// on the number of blocks nor on where they are cut (see above), so neither do the
    /// results: the plan decides the speed only. The storage is reused: blocks are planned
    /// again at every near build, which must not allocate in the steady state.
    pub fn replan(&mut self, threads: usize, n: usize, ss: &PairList, sw: &PairList) {
        let p = threads.min((ss.len() + sw.len()) / grain::PAIRS).max(1);
        self.threads = threads.max(1);
        self.sphere_at.clear();
        self.sphere_at.push(0);
        self.planned.clear();
        if p > 1 {
            self.cut_by_work(p, n, ss, sw);
        } else {
            // One block: no cut to place and no drift to watch.
            self.planned.push(0);
        }
        self.sphere_at.push(n as u32);
        let at = |l: &PairList, out: &mut Vec<usize>, sphere_at: &[u32]| {
            out.clear();
            out.extend(
                sphere_at
                    .iter()
                    .map(|&s| l.pairs.partition_point(|q| q.0 < s)),
            );
        };
        at(ss, &mut self.ss_at, &self.sphere_at);
        at(sw, &mut self.sw_at, &self.sphere_at);
        self.boundary.clear();
        self.boundary.resize(n, false);
        // The last block has no later block to reach into.
        for b in 0..p - 1 {
            for &(_, j) in &ss.pairs[self.ss_at[b]..self.ss_at[b + 1]] {
                if j >= self.sphere_at[b + 1] {
                    self.boundary[j as usize] = true;
                }
            }
        }
        self.boundary_list.clear();
        self.boundary_list.extend(
            self.boundary
                .iter()
                .enumerate()
                .filter(|(_, &x)| x)
                .map(|(s, _)| s as u32),
        );
        self.spill_room.clear();
        for b in 0..p {
            let by = &self.boundary;
            let ss_room = ss.pairs[self.ss_at[b]..self.ss_at[b + 1]]
                .iter()
                .map(|&(i, j)| usize::from(by[i as usize]) + usize::from(by[j as usize]))
                .sum::<usize>();
            let sw_room = sw.pairs[self.sw_at[b]..self.sw_at[b + 1]]
                .iter()
                .filter(|&&(i, _)| by[i as usize])
                .count();
            self.spill_room.push(ss_room + sw_room);
        }
    }

    /// The first spheres of blocks 1..p of `n` spheres, pushed onto `sphere_at` (which holds
    /// block 0's), and
    /// every block's planned work: one pass over the spheres in order, both lists' visited
    /// pairs merged by their first sphere (both are sorted by it); block b starts at the first
    /// sphere before which the work done reaches b/p of the total.
    fn cut_by_work(&mut self, p: usize, n: usize, ss: &PairList, sw: &PairList) {
        // The k-th pair the kernels visit.
        let visited = |l: &PairList, k: usize| -> Option<usize> {
            if l.near_ok {
                l.near.get(k).map(|&q| q as usize)
            } else {
                (k < l.len()).then_some(k)
            }
        };
        let first = |l: &PairList, k: usize| visited(l, k).map(|q| l.pairs[q].0);
        let weight = |l: &PairList, k: usize| {
            visited(l, k).map(|q| Self::work(1, u64::from(l.gate[q].active)))
        };
        let work = |l: &PairList| (0..).map_while(|k| weight(l, k)).sum::<u64>();
        let total = work(ss) + work(sw);
        let (mut a, mut c, mut done, mut cut) = (0usize, 0usize, 0u64, 0u64);
        loop {
            let s = match (first(ss, a), first(sw, c)) {
                (None, None) => break,
                (x, y) => x.unwrap_or(u32::MAX).min(y.unwrap_or(u32::MAX)),
            };
            while self.sphere_at.len() < p && done * p as u64 >= total * self.sphere_at.len() as u64
            {
                self.sphere_at.push(s);
                self.planned.push(done - cut);
                cut = done;
            }
            while first(ss, a) == Some(s) {
                done += weight(ss, a).unwrap_or(0);
                a += 1;
            }
            while first(sw, c) == Some(s) {
                done += weight(sw, c).unwrap_or(0);
                c += 1;
            }
        }
        self.planned.push(total - cut);
        // Blocks left without pairs start at the end.
        self.planned.resize(p, 0);
        self.sphere_at.resize(p, n as u32);
    }

    /// True when the kernel work the blocks just did (`work[b]`, added by
    /// [`PairList::evaluate_blocks`]) has moved away from the plan by more than 5 % of a
    /// block's share in some block: contacts have formed or broken unevenly since, and a plan
    /// from the current gates would balance the threads again. (A plan is a few serial passes
    /// over the lists, of the order of the near build it usually comes with; 5 % of imbalance
    /// costs 2.5 % of the kernels' time at every step.)
    pub fn drifted(&self, work: &[u64]) -> bool {
        let p = self.planned.len();
        if p <= 1 || work.len() != p {
            return false;
        }
        let share = self.planned.iter().sum::<u64>() / p as u64;
        work.iter()
            .zip(&self.planned)
            .any(|(&w, &q)| w.abs_diff(q) * 20 > share)
    }

    /// The kernel work of `visited` visited pairs of which `touching` touch, in units of a
    /// visited pair that does not touch: one that touches costs [`Self::TOUCH_COST`] more (the
    /// force law, the history and the contribution it writes). Measured on bench scenario A
    /// (20,000 spheres, 2 threads) by timing each thread's block over the bench's 2,520 steps:
    /// a visited pair cost 13.7 ns and a touching one 94 ns more, a ratio of 6.9. Cut at equal
    /// halves of the Verlet pairs (the plan before this one), the blocks held 30,760 and
    /// 29,876 visited pairs but 18,045 and 11,200 touching ones (the bottom of a settled
    /// packing is denser), and took 5.33 s and 3.68 s.
    #[inline]
    pub fn work(visited: u64, touching: u64) -> u64 {
        visited + Self::TOUCH_COST * touching
    }

    /// See [`Self::work`].
    pub const TOUCH_COST: u64 = 6;
}

/// The kernel loop over the near pairs of one run of consecutive pairs (a half of
/// [`PairList::evaluate`], or one block's run of [`PairList::evaluate_blocks`]), in list order;
/// `sink` gets each non-empty contribution. With `WIDE`, the loop compiled for AVX
/// ([`super::wide`]), which only a processor with AVX may ask for (asserted).
///
/// Why `WIDE` is a parameter of the whole chain down from `evaluate`: the kernel and the sink
/// are closures made by the caller, and each must be inlined into its loop (out of line, the
/// `Geometry` the kernel builds goes through the stack, see [`crate::physics::contact::update_for`]).
/// A closure called from both copies of the loop has two call sites, and the compiler left such
/// a closure out of line before (a sink shared by two kernels: 4.8 % of a mini shear run). With
/// `WIDE` a constant, the callers make their closures once per copy, each called by one loop.
#[inline(always)]
pub(super) fn run<const WIDE: bool, F, S>(r: Run, kernel: &F, sink: S) -> u64
where
    F: Fn((u32, u32), &mut Gate, Springs) -> Option<Contribution>,
    S: FnMut((u32, u32), &Contribution),
{
    #[cfg(target_arch = "x86_64")]
    if WIDE {
        super::wide::assert_avx();
        // SAFETY: the processor has AVX, asserted just above.
        return unsafe { run_avx(r, kernel, sink) };
    }
    run_any(r, kernel, sink)
}

/// [`run_any`] compiled for AVX (with the kernel and sink inlined into it).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx")]
fn run_avx<F, S>(r: Run, kernel: &F, sink: S) -> u64
where
    F: Fn((u32, u32), &mut Gate, Springs) -> Option<Contribution>,
    S: FnMut((u32, u32), &Contribution),
{
    run_any(r, kernel, sink)
}

/// The loop of [`run`], for any processor.
#[inline(always)]
fn run_any<F, S>(r: Run, kernel: &F, mut sink: S) -> u64
where
    F: Fn((u32, u32), &mut Gate, Springs) -> Option<Contribution>,
    S: FnMut((u32, u32), &Contribution),
{
    let Run {
        pairs,
        gate,
        hist,
        rolling,
        out,
        live,
        near,
        base,
    } = r.trimmed();
    for m in 0..AHEAD {
        fetch_ahead(near, base, m, gate, hist, out);
    }
    let mut touching = 0;
    for (m, &q) in near.iter().enumerate() {
        fetch_ahead(near, base, m + AHEAD, gate, hist, out);
        let k = q as usize - base;
        let was_active = gate[k].active;
        let springs = Springs {
            hist: &mut hist[k],
            rolling: &mut rolling[k],
        };
        match kernel(pairs[k], &mut gate[k], springs) {
            Some(c) => {
                touching += 1;
                made(c, pairs[k], &mut out[k], &mut live[k], &mut sink);
            }
            None => left(was_active, &mut out[k], &mut live[k]),
        }
    }
    touching
}

/// Fetches the history and output slot of near pair `m` of a run into the cache if it was
/// touching (see [`AHEAD`]); if it was not, those of the run's first pair, which stay cached.
///
/// Without a branch on the gate: about half of a settled packing's near pairs touch, at random,
/// so a branch on `active` was mispredicted about every other pair. Masking the index instead
/// (perf on bench scenario A, 1 thread, 4,000 steps, two runs of each build): the kernel's
/// samples against the integration's went from 9.78 and 9.10 to 8.47 and 8.48 (10 % less);
/// prefetching every near pair's lines, touching or not, gave 10.0 (more lines fetched).
#[inline(always)]
pub(super) fn fetch_ahead(
    near: &[u32],
    base: usize,
    m: usize,
    gate: &[Gate],
    hist: &[History],
    out: &[Contribution],
) {
    if let Some(&q) = near.get(m) {
        let k = q as usize - base;
        let k = k & (gate[k].active as usize).wrapping_neg();
        prefetch(&hist[k]);
        prefetch(&out[k]);
    }
}

/// A pair's output slot and live flag when its kernel made the contribution `c`, which goes to
/// `sink` unless it is empty.
#[inline(always)]
pub(super) fn made<S: FnMut((u32, u32), &Contribution)>(
    c: Contribution,
    pair: (u32, u32),
    out: &mut Contribution,
    live: &mut bool,
    sink: &mut S,
) {
    *out = c;
    *live = !c.is_empty();
    if *live {
        sink(pair, &c);
    }
}

/// A pair's output slot and live flag when its kernel found it not touching.
///
/// Written only if the slot still holds an old contact, so far candidate pairs cost no store. A
/// slot whose history was inactive is already empty (a contribution is only stored by a contact
/// that became active, and deactivation clears it), so only a slot active until now
/// (`was_active`) needs the read. (The test is `is_empty`, not `fn_mag != 0`: a contact that
/// left with zero normal force but a shear force, as a bonded pair exactly at its reference
/// overlap, would otherwise stay live with last step's force.)
#[inline(always)]
pub(super) fn left(was_active: bool, out: &mut Contribution, live: &mut bool) {
    if was_active && !out.is_empty() {
        *out = Contribution::default();
        *live = false;
    }
}

/// How many pairs ahead [`PairList::evaluate`] fetches the history and output slot of a pair that
/// was touching: a candidate takes ~14 ns on average on scenario A (1 thread), so 8 ahead is
/// ~110 ns of work, about a memory latency. 4 and 16 were no better (each against 8, 5
/// side-by-side repetitions: 4 kernel 1.11× but full step 0.82×, 16 kernel 0.88×); with the
/// prefetch branch-free, 5 and 12 changed nothing in perf's samples.
pub(super) const AHEAD: usize = 8;

/// Asks for the cache lines of `x` to be loaded (a hint: no effect on any value).
#[inline(always)]
fn prefetch<T>(x: &T) {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        let p = (x as *const T).cast::<i8>();
        let size = std::mem::size_of::<T>();
        // SAFETY: `_mm_prefetch` needs SSE, which every x86_64 processor has (it is in the
        // target's baseline); a prefetch reads nothing into the program and never faults.
        unsafe {
            let mut at = 0;
            while at < size {
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(at));
                at += 64;
            }
            // The last byte's line, unless the type lies on whole lines (a `History`): then the
            // loop has fetched them all, and the last byte is in the last line fetched.
            if !(std::mem::align_of::<T>().is_multiple_of(64) && size.is_multiple_of(64)) {
                _mm_prefetch::<_MM_HINT_T0>(p.wrapping_add(size - 1));
            }
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = x;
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
    fn touching(kn: f64) -> History {
        History {
            kn,
            ks: kn,
            shear: Vec3::new(kn, 0.0, 0.0),
            ..Default::default()
        }
    }

    /// A rebuild keeps the three parts of the state of the pairs still listed together (gate,
    /// history, rolling moment), and gives new pairs empty ones; `set_bond` sets the bond in
    /// the gate and leaves whether the pair touches alone.
    #[test]
    fn replace_and_set_bond_keep_the_parts_of_a_pair_together() {
        let mut l = PairList::default();
        l.replace(vec![(0, 1), (0, 2), (1, 2)]);
        l.hist[0] = touching(1.0);
        l.gate[0].active = true;
        l.hist[2] = touching(3.0);
        l.gate[2].active = true;
        l.rolling[2] = Vec3::new(0.0, 0.0, 3.0);
        l.set_bond(2, Some((1e-5, LinearPart::Bilateral)));
        assert_eq!(l.gates()[2].part, Some(LinearPart::Bilateral));
        assert_eq!(l.gates()[2].reference, 1e-5);
        assert!(l.touching(2));
        l.replace(vec![(0, 1), (0, 3), (1, 2), (2, 3)]);
        assert_eq!(l.hist[0], touching(1.0));
        assert!(l.touching(0));
        assert_eq!(l.hist[1], History::default());
        assert_eq!(l.gates()[1], Gate::default());
        assert_eq!(l.gates()[2].part, Some(LinearPart::Bilateral));
        assert_eq!(l.gates()[2].reference, 1e-5);
        assert_eq!(l.hist[2], touching(3.0));
        assert_eq!(l.rolling[2], Vec3::new(0.0, 0.0, 3.0));
        assert_eq!(l.hist[3], History::default());
        assert_eq!(l.rolling[3], Vec3::zeros());
        assert_eq!(l.active(), 2);
        l.set_bond(2, None);
        assert_eq!(
            l.gates()[2],
            Gate {
                active: true,
                ..Gate::default()
            }
        );
    }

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
    /// The blocks are cut where the kernel work, not the pair count, is halved: a chain of
    /// spheres whose first quarter touches its neighbours. Each block's planned work is the
    /// work of its own pairs counted pair by pair, the two differ by less than twice one
    /// sphere's pairs, and the plan flags work that drifts from it by more than 5 % of a
    /// block's share.
    #[test]
    fn blocks_balance_the_kernel_work() {
        let n = 4000u32;
        let ss: Vec<(u32, u32)> = (0..n - 2).flat_map(|i| [(i, i + 1), (i, i + 2)]).collect();
        let mut l = PairList::default();
        l.replace(ss);
        for k in 0..l.len() {
            if l.pairs[k].0 < n / 4 {
                l.hist[k] = touching(1.0);
                l.gate[k].active = true;
            }
        }
        let sw = PairList::default();
        let mut b = Blocks::default();
        b.replan(2, n as usize, &l, &sw);
        assert_eq!(b.sphere_at.len(), 3);
        // By pair count the cut would be at the middle sphere; by work it is earlier.
        let cut = b.sphere_at[1];
        assert!(cut < n / 2, "cut at sphere {cut}");
        let work_of = |lo: u32, hi: u32| -> u64 {
            l.pairs
                .iter()
                .zip(l.gates())
                .filter(|(p, _)| p.0 >= lo && p.0 < hi)
                .map(|(_, g)| Blocks::work(1, u64::from(g.active)))
                .sum()
        };
        assert_eq!(b.planned, vec![work_of(0, cut), work_of(cut, n)]);
        // A sphere's pairs: two, touching (work 2 × 7). The cut falls after the sphere whose
        // work takes the first block past half the total, so the first holds less than one
        // sphere's work more than half, the second as much less.
        let one_sphere = 2 * Blocks::work(1, 1);
        assert!(
            b.planned[0].abs_diff(b.planned[1]) < 2 * one_sphere,
            "{:?}",
            b.planned
        );
        assert_eq!(b.ss_at[1], l.pairs.partition_point(|p| p.0 < cut));
        assert!(!b.drifted(&b.planned));
        let share = (b.planned[0] + b.planned[1]) / 2;
        let off = share / 10;
        assert!(b.drifted(&[b.planned[0] + off, b.planned[1] - off]));
        assert!(!b.drifted(&[b.planned[0] + off / 3, b.planned[1]]));
        // One thread: one block, never replanned for drift.
        let mut one = Blocks::default();
        one.replan(1, n as usize, &l, &sw);
        assert_eq!(one.sphere_at, vec![0, n]);
        assert!(!one.drifted(&[0]));
    }
}
