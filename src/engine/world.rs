//! The simulated world and its time step.

use super::contacts::{pairwise, Blocks, Contribution, Gate, PairList, SphereIndex, Spilled, Sums};
use super::integrate::{self, KineticEnergy};
use super::lanes::PlainSpheres;
use super::state::State;
use super::wall::Wall;
use super::{grain, grid, place, reach, touched, wide, Vec3};
use crate::physics::bond::parallel_bond::{self as pbond, BondParams, BondState};
use crate::physics::contact::{self, Geometry, PairLaw, Springs};
use rayon::prelude::*;

/// Materials and the contact law of every pair of them.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct MaterialTable {
    pub names: Vec<String>,
    pub density: Vec<f64>,
    /// `laws[a * n + b]`, symmetric; `None` where the pair was not defined.
    pub laws: Vec<Option<PairLaw>>,
}

impl MaterialTable {
    pub fn len(&self) -> usize {
        self.names.len()
    }
    pub fn is_empty(&self) -> bool {
        self.names.is_empty()
    }
    #[inline]
    pub fn law(&self, a: u16, b: u16) -> Option<&PairLaw> {
        self.laws[a as usize * self.names.len() + b as usize].as_ref()
    }
    pub fn index(&self, name: &str) -> Option<u16> {
        self.names.iter().position(|n| n == name).map(|i| i as u16)
    }
    /// Every law of the table is [`PairLaw::is_plain`].
    pub fn is_plain(&self) -> bool {
        self.laws.iter().flatten().all(PairLaw::is_plain)
    }
}

/// Global parameters of a run.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct Params {
    pub dt: f64,
    pub gravity: Vec3,
    /// Local damping ratio.
    pub damping: f64,
    /// Verlet skin: pairs closer than `r1 + r2 + skin` are kept as candidates.
    pub skin: f64,
    /// Rotation scheme of aspherical bodies.
    pub rotation: integrate::RotationScheme,
}

/// A rubber fibre: a chain of consecutive spheres (each a free body) joined by bonds.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Fibre {
    pub first_sphere: u32,
    pub spheres: u32,
    pub first_bond: u32,
    /// Length along the chain of sphere centres when the fibre was made.
    pub rest_length: f64,
}

/// The bonds of all fibres, sorted by `(i, j)` with `i < j`.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Bonds {
    pub params: BondParams,
    pub pairs: Vec<(u32, u32)>,
    pub state: Vec<BondState>,
    /// This step's contributions; `fn_mag` holds the bond normal force, tension positive.
    pub out: Vec<Contribution>,
}

/// Counters and per-step observables.
#[derive(Debug, Clone, Default, serde::Serialize, serde::Deserialize)]
pub struct Stats {
    pub rebuilds: u64,
    /// Builds of the near lists (see [`World::update_lists`]).
    #[serde(default)]
    pub near_builds: u64,
    /// Plans of the threads' blocks (see [`Blocks`]): at list and near builds, and when the
    /// kernels' work has drifted from the plan. A count of the speed's bookkeeping, which
    /// differs between thread counts: not saved.
    #[serde(skip)]
    pub block_plans: u64,
    /// Steps whose list test took the exact pass over the spheres, the bodies' bound
    /// ([`super::reach`]) not sufficing (bookkeeping of the speed: not saved).
    #[serde(skip)]
    pub exact_tests: u64,
    pub kinetic: Vec<KineticEnergy>,
}

/// The state of a simulation plus what is needed to advance it.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct World {
    pub state: State,
    pub walls: Vec<Wall>,
    pub materials: MaterialTable,
    pub params: Params,
    pub time: f64,
    pub step: u64,
    /// Sphere–sphere candidates `(i, j)`.
    pub contacts: PairList,
    /// Sphere–wall candidates `(sphere, wall)`.
    pub wall_contacts: PairList,
    pub bonds: Bonds,
    pub fibres: Vec<Fibre>,
    /// Constant external loads `(body, force, moment)` added every step (tip loads in the fibre
    /// calibration tests; a user-applied load).
    pub external: Vec<(u32, Vec3, Vec3)>,
    pub stats: Stats,
    build_pos: Vec<Vec3>,
    build_wall_disp: Vec<Vec3>,
    built: bool,
    /// Which list entries each sphere sums (rebuilt with the lists; workspace, not state).
    index: SphereIndex,
    /// How far this step's sums were already made by the kernels (see
    /// [`Self::sphere_forces`]): [`Scattered::None`] makes [`Self::sum_forces`] gather them.
    #[serde(skip)]
    scattered: Scattered,
    /// The blocks of spheres whose sums the kernels make (planned for the current lists and
    /// thread count; workspace).
    #[serde(skip)]
    blocks: Blocks,
    /// The kernel work each block did this step (see [`Blocks::drifted`]; workspace).
    #[serde(skip)]
    block_work: Vec<u64>,
    /// Per block: the contributions its kernels made this step to boundary spheres, in the
    /// order made (see [`Blocks`]; workspace of [`Self::sum_forces`]).
    #[serde(skip)]
    spills: Vec<Vec<Spilled>>,
    /// Width of the near lists as a fraction of the skin (see [`World::update_lists`]); 1 or
    /// more visits every pair of the Verlet lists. A numerical setting: no result depends on it.
    #[serde(skip, default = "default_near_fraction")]
    pub near_fraction: f64,
    /// Whether spherical bodies carry their orientation forward (default true, as YADE's
    /// integrator does). A sphere's orientation enters no force, no position and no velocity
    /// (a clump's members are placed by the clump's own, which is always integrated): switched
    /// off, spherical bodies keep the orientation they have, every other variable of the run is
    /// the same bit for bit, and a step is cheaper by the turn (a norm, a division, a sine and a
    /// cosine per sphere). LIGGGHTS' `fix nve/sphere` does not track it either. Off only where no
    /// output reads spherical bodies' orientations (the diagnostics' mean rotation and the
    /// cross-check's rotation probes do). Set by the caller, not saved in checkpoints.
    #[serde(skip, default = "default_sphere_orientation")]
    pub sphere_orientation: bool,
    /// When near lists are judged not to pay for their build (see [`NEAR_PAYBACK`], the
    /// default); 0 keeps them always. Numerical, like `near_fraction`.
    #[serde(skip, default = "default_near_payback")]
    pub near_payback: f64,
    /// Sphere positions and wall displacements when the near lists were built (workspace).
    #[serde(skip)]
    near_pos: Vec<Vec3>,
    #[serde(skip)]
    near_wall_disp: Vec<Vec3>,
    /// The near lists hold every pair until the next rebuild of the Verlet lists: the last ones
    /// did not last long enough to pay for their build (see [`NEAR_PAYBACK`]).
    #[serde(skip)]
    near_all: bool,
    /// Step of the last near build.
    #[serde(skip)]
    near_step: u64,
    /// The margin the near lists were built with (∞: every pair). Their validity is judged by
    /// it, not by the current setting, which may have been changed by hand since.
    #[serde(skip)]
    near_built: f64,
    /// The bodies' poses at the last Verlet and near builds, and the bound on the spheres'
    /// moves since then taken after the last placing of the members, tagged with the step and
    /// the build counts it is for ([`super::reach`]; workspace).
    #[serde(skip)]
    reach_verlet: reach::Snapshot,
    #[serde(skip)]
    reach_near: reach::Snapshot,
    #[serde(skip)]
    reach_bound: Option<BoundFor>,
    /// The spheres the current near lists and bonds can give a contribution
    /// ([`touched`]; workspace).
    #[serde(skip)]
    touched: touched::Touched,
    /// The sums were last zeroed (all, or the touched ones) for this state of the lists: every
    /// sphere the lists cannot touch holds +0 until they change.
    #[serde(skip)]
    zeroed_for: Option<touched::Tag>,
}

/// The default width of the near lists, a fraction of the skin: on bench scenario A (skin
/// 0.5 mm = r) it keeps the pairs within 0.1 mm, 2.86 per sphere of the Verlet list's 8.23.
pub const NEAR_FRACTION: f64 = 0.2;

/// A near list pays for its build (a distance for every pair of the Verlet lists, about what
/// a kernel visit of a far pair costs) when the visits it saves over its life, `steps × (pairs
/// − near pairs)`, exceed this many times the pairs. When one falls short, the kernels visit
/// every pair until the Verlet lists are rebuilt, and the next one is tried. Where spheres move
/// fast for a narrow skin (a deposition with a skin of 0.2 r), near lists would be rebuilt
/// every few steps; on a packing at rest they last as long as the Verlet lists.
pub const NEAR_PAYBACK: f64 = 2.0;

fn default_sphere_orientation() -> bool {
    true
}

fn default_near_fraction() -> f64 {
    NEAR_FRACTION
}

fn default_near_payback() -> f64 {
    NEAR_PAYBACK
}

/// The sphere–sphere near list ([`World::near_lists`]).
#[derive(Debug, Clone, Copy)]
pub struct NearLists {
    /// Pairs in it, and in the Verlet list.
    pub pairs: usize,
    pub candidates: usize,
    /// The margin it was built with (∞: every pair of the Verlet list).
    pub margin: f64,
    /// It holds every pair until the next Verlet rebuild, because the last near lists did not
    /// last long enough to pay for their build.
    pub all_until_rebuild: bool,
}

/// The bodies' bound on the spheres' moves since the Verlet and near builds, and the step,
/// Verlet builds and near builds it was taken for ([`reach`]).
type BoundFor = ((u64, u64, u64), (f64, f64));

/// How far the spheres and walls have moved since the Verlet and the near lists were built.
struct Moved {
    /// Largest sphere displacement since the Verlet lists were built (∞ if not built).
    sphere: f64,
    wall: f64,
    /// The same since the near lists were built.
    sphere_near: f64,
    wall_near: f64,
}

/// Which of this step's per-sphere sums the kernels have already added up (for all but the
/// boundary spheres of [`Blocks`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
enum Scattered {
    #[default]
    None,
    /// The sphere–sphere contributions.
    Spheres,
    /// The sphere–sphere and then the sphere–wall contributions.
    SpheresAndWalls,
}

/// Read-only view of what the contact kernels need.
pub(super) struct Kin<'a> {
    pub pos: &'a [Vec3],
    pub vel: &'a [Vec3],
    pub radius: &'a [f64],
    pub body: &'a [u32],
    pub material: &'a [u16],
    pub omega: &'a [Vec3],
    pub mass: &'a [f64],
}

impl<'a> Kin<'a> {
    /// The kernels' view of `st` beside its per-sphere force and torque sums, which the serial
    /// kernels write.
    fn with_sums(st: &'a mut State) -> (Self, &'a mut [Vec3], &'a mut [Vec3]) {
        let (sp, bd) = (&mut st.spheres, &st.bodies);
        (
            Kin {
                pos: &sp.pos,
                vel: &sp.vel,
                radius: &sp.radius,
                body: &sp.body,
                material: &sp.material,
                omega: &bd.omega,
                mass: &bd.mass,
            },
            &mut sp.force,
            &mut sp.torque,
        )
    }

    fn of(st: &'a State) -> Self {
        Kin {
            pos: &st.spheres.pos,
            vel: &st.spheres.vel,
            radius: &st.spheres.radius,
            body: &st.spheres.body,
            material: &st.spheres.material,
            omega: &st.bodies.omega,
            mass: &st.bodies.mass,
        }
    }
}

/// Runs the caller's `$evaluate!(plain, wide)` with the kernel this step takes: `plain` when
/// every law of the material table is plain (`contact::update_for::<true>`), `wide` when the
/// loops' AVX copies run (`wide::avx`). Each arm makes its own closures, so each is inlined into
/// its own loop (see `PairList::evaluate_blocks` and `contacts::run`).
macro_rules! for_each_kernel {
    ($materials:expr, $evaluate:ident) => {
        match ($materials.is_plain(), wide::avx()) {
            (true, true) => $evaluate!(true, true),
            (true, false) => $evaluate!(true, false),
            (false, true) => $evaluate!(false, true),
            (false, false) => $evaluate!(false, false),
        }
    };
}

/// All sphere–sphere contacts of `list`, in parallel (see [`PairList::evaluate`]).
fn sphere_contacts(
    kin: &Kin,
    materials: &MaterialTable,
    list: &mut PairList,
    live: &mut [bool],
    dt: f64,
) {
    macro_rules! evaluate {
        ($plain:literal, $wide:literal) => {
            list.evaluate::<$wide, _>(
                live,
                pairwise(|(i, j), g, s| {
                    sphere_sphere::<$plain>(kin, materials, i as usize, j as usize, g, s, dt)
                }),
            )
        };
    }
    if let Some(lanes) = PlainSpheres::for_step(kin, materials, dt) {
        list.evaluate::<true, _>(live, lanes);
        return;
    }
    for_each_kernel!(materials, evaluate);
}

impl World {
    pub fn new(state: State, walls: Vec<Wall>, materials: MaterialTable, params: Params) -> Self {
        World {
            state,
            walls,
            materials,
            params,
            time: 0.0,
            step: 0,
            contacts: PairList::default(),
            wall_contacts: PairList::default(),
            bonds: Bonds::default(),
            fibres: Vec::new(),
            external: Vec::new(),
            stats: Stats::default(),
            build_pos: Vec::new(),
            build_wall_disp: Vec::new(),
            built: false,
            index: SphereIndex::default(),
            scattered: Scattered::None,
            blocks: Blocks::default(),
            block_work: Vec::new(),
            spills: Vec::new(),
            sphere_orientation: true,
            near_fraction: NEAR_FRACTION,
            near_payback: NEAR_PAYBACK,
            near_pos: Vec::new(),
            near_wall_disp: Vec::new(),
            near_all: false,
            near_step: 0,
            near_built: f64::INFINITY,
            reach_verlet: reach::Snapshot::default(),
            reach_near: reach::Snapshot::default(),
            reach_bound: None,
            touched: touched::Touched::default(),
            zeroed_for: None,
        }
    }

    /// Joins the spheres `first..first+n` (consecutive, each a free body) into a fibre by bonds
    /// between neighbours, made at the current positions: every bond starts unloaded and the
    /// linear part of the contact between bonded spheres takes the present overlap as reference.
    pub fn add_fibre(&mut self, first: u32, n: u32) {
        let sp = &self.state.spheres;
        let first_bond = self.bonds.pairs.len() as u32;
        let mut len = 0.0;
        for k in first..first + n - 1 {
            let (i, j) = (k as usize, k as usize + 1);
            let d = sp.pos[j] - sp.pos[i];
            let dist = d.norm();
            len += dist;
            self.bonds.pairs.push((k, k + 1));
            self.bonds.state.push(BondState {
                intact: true,
                fresh: true,
                section: pbond::Section::new(&self.bonds.params, sp.radius[i], sp.radius[j]),
                reference_overlap: sp.radius[i] + sp.radius[j] - dist,
                normal: d / dist,
                ..Default::default()
            });
            self.bonds.out.push(Contribution::default());
        }
        self.fibres.push(Fibre {
            first_sphere: first,
            spheres: n,
            first_bond,
            rest_length: len,
        });
        self.built = false;
    }

    /// Marks the candidate pairs that are bonded, so their linear contact acts as
    /// `bonds.params.linear_part` says.
    fn mark_bonded_pairs(&mut self) {
        let part = self.bonds.params.linear_part;
        for (p, b) in self.bonds.pairs.iter().zip(&self.bonds.state) {
            if let Ok(k) = self.contacts.pairs.binary_search(p) {
                self.contacts
                    .set_bond(k, b.intact.then_some((b.reference_overlap, part)));
            }
        }
    }

    /// How far spheres and walls have moved since the lists were built: one pass over the
    /// spheres for both lists.
    fn moved(&self) -> Moved {
        let pos = &self.state.spheres.pos;
        let n = pos.len();
        let (built, near) = (
            self.built && self.build_pos.len() == n,
            self.near_pos.len() == n,
        );
        let at = |q: &[Vec3], k: usize, ok: bool| if ok { q[k] } else { pos[k] };
        let (sq, sq_near) = (0..n)
            .into_par_iter()
            .with_min_len(grain::REBUILD_TEST)
            .map(|k| {
                let p = pos[k];
                (
                    (p - at(&self.build_pos, k, built)).norm_squared(),
                    (p - at(&self.near_pos, k, near)).norm_squared(),
                )
            })
            .reduce(|| (0.0, 0.0), |a, b| (a.0.max(b.0), a.1.max(b.1)));
        self.with_walls(
            if built { sq.sqrt() } else { f64::INFINITY },
            if near { sq_near.sqrt() } else { f64::INFINITY },
        )
    }

    /// The spheres' moves `sphere` and `sphere_near` since the Verlet and near builds, with the
    /// walls' since then.
    fn with_walls(&self, sphere: f64, sphere_near: f64) -> Moved {
        let wall = |from: &[Vec3]| {
            if from.len() != self.walls.len() {
                return f64::INFINITY;
            }
            self.walls
                .iter()
                .zip(from)
                .map(|(w, d)| (w.displacement - d).norm())
                .fold(0.0, f64::max)
        };
        Moved {
            sphere,
            wall: wall(&self.build_wall_disp),
            sphere_near,
            wall_near: wall(&self.near_wall_disp),
        }
    }

    /// The moves since the builds from the bodies' bound ([`reach`]), if it was taken for this
    /// step's positions and the current lists: at least what [`Self::moved`] gives.
    fn moved_bound(&self) -> Option<Moved> {
        let n = self.state.spheres.len();
        let lists = (self.built && self.build_pos.len() == n) && self.near_pos.len() == n;
        let tag = (self.step, self.stats.rebuilds, self.stats.near_builds);
        match self.reach_bound {
            Some((at, (sphere, near))) if lists && at == tag => Some(self.with_walls(sphere, near)),
            _ => None,
        }
    }

    /// True when some sphere (or wall) has moved far enough to invalidate the Verlet lists.
    fn needs_rebuild(&self, m: &Moved) -> bool {
        // Sphere pairs approach by at most twice the largest sphere displacement; a sphere and a
        // wall by the sum of both displacements.
        let half = 0.5 * self.params.skin;
        !self.built || m.sphere > half || m.sphere + m.wall > 2.0 * half
    }

    /// The width of the next near lists (∞: every pair of the Verlet lists).
    fn near_margin(&self) -> f64 {
        let on = self.near_fraction > 0.0 && self.near_fraction < 1.0;
        if self.near_all || !on {
            f64::INFINITY
        } else {
            self.near_fraction * self.params.skin
        }
    }

    /// True when both near lists were built for the current Verlet lists.
    fn near_built_for_lists(&self) -> bool {
        self.contacts.near_ok() && self.wall_contacts.near_ok()
    }

    /// True when the near lists hold every pair that can touch at the current positions.
    fn near_fits(&self, m: &Moved) -> bool {
        if !self.near_built_for_lists() {
            return false;
        }
        // Judged by the margin they were built with: near lists built narrower than the current
        // setting stay valid by their own margin; wider ones (the setting was narrowed by hand)
        // are built again at once.
        let margin = self.near_built;
        if margin > self.near_margin() {
            return false;
        }
        if margin.is_infinite() {
            return true;
        }
        // As for the skin: a pair left out was at least `margin` from touching when the list
        // was built. The factor leaves room for the rounding of the distances (1e-16 relative).
        let reach = margin * (1.0 - 1e-6);
        2.0 * m.sphere_near < reach && m.sphere_near + m.wall_near < reach
    }

    /// Builds both near lists at the current positions: the pairs of the Verlet lists within the
    /// near margin of touching (all of them if it is infinite).
    fn build_near(&mut self) {
        let margin = self.near_margin();
        let sp = &self.state.spheres;
        if margin.is_infinite() {
            self.contacts.build_near(|_| true);
            self.wall_contacts.build_near(|_| true);
        } else {
            self.contacts.build_near(|(i, j)| {
                let (i, j) = (i as usize, j as usize);
                let reach = sp.radius[i] + sp.radius[j] + margin;
                (sp.pos[j] - sp.pos[i]).norm_squared() < reach * reach
            });
            let walls = &self.walls;
            self.wall_contacts.build_near(|(s, w)| {
                let (s, w) = (s as usize, w as usize);
                walls[w].may_touch(&sp.pos[s], sp.radius[s], margin)
            });
        }
        self.near_pos.clone_from(&sp.pos);
        self.reach_near.take(&self.state.bodies, &sp.pos, &sp.local);
        self.near_wall_disp.clear();
        self.near_wall_disp
            .extend(self.walls.iter().map(|w| w.displacement));
        self.near_step = self.step;
        self.near_built = margin;
        self.stats.near_builds += 1;
        // The blocks are cut by the work of the pairs the kernels visit: planned again.
        self.blocks.threads = 0;
    }

    /// Builds the near lists if they do not describe the current lists (changed by hand, or
    /// read from a checkpoint): for the stages called without [`Self::update_lists`].
    fn check_near(&mut self) {
        if !self.near_built_for_lists() {
            self.build_near();
        }
    }

    /// Sets the Verlet skin. A different skin makes the lists be built again at the next step
    /// (lists built for a narrower skin would miss pairs the wider one lets approach), carrying
    /// the histories over as any rebuild does: no result depends on the skin, only the speed.
    pub fn set_skin(&mut self, skin: f64) {
        if skin != self.params.skin {
            self.params.skin = skin;
            self.built = false;
        }
    }

    /// Rebuilds both candidate lists, carrying contact histories over.
    pub fn rebuild_lists(&mut self) {
        let sp = &self.state.spheres;
        let pairs = grid::build_pairs(&sp.pos, &sp.radius, &sp.body, self.params.skin);
        self.contacts.replace(pairs);
        self.mark_bonded_pairs();
        let skin = self.params.skin;
        let sp = &self.state.spheres;
        let walls = &self.walls;
        let mut wpairs = Vec::new();
        for s in 0..sp.len() {
            for (w, wall) in walls.iter().enumerate() {
                if wall.geometry(&sp.pos[s], sp.radius[s], skin).is_some() {
                    wpairs.push((s as u32, w as u32));
                }
            }
        }
        self.wall_contacts.replace(wpairs);
        self.index.rebuild(
            sp.len(),
            &self.contacts.pairs,
            &self.wall_contacts.pairs,
            &self.bonds.pairs,
        );
        self.index
            .refresh_live(&self.contacts.out, &self.wall_contacts.out);
        self.blocks.threads = 0;
        // Near lists are tried again with every Verlet list.
        self.near_all = false;
        self.build_pos.clone_from(&sp.pos);
        self.reach_verlet
            .take(&self.state.bodies, &sp.pos, &sp.local);
        self.build_wall_disp = self.walls.iter().map(|w| w.displacement).collect();
        self.built = true;
        self.stats.rebuilds += 1;
    }

    /// Advances the world by one time step: [`Self::compute_forces`] then [`Self::integrate`].
    pub fn step(&mut self) {
        self.compute_forces();
        self.integrate();
    }

    /// First half of a step: neighbour lists, contact forces at the current positions, their sums
    /// per body and per wall, and the servo velocities. Observables read between this and
    /// [`Self::integrate`] all refer to the same instant `time`.
    pub fn compute_forces(&mut self) {
        self.update_lists();
        self.sphere_forces();
        self.wall_forces();
        self.bond_forces();
        self.sum_forces();
    }

    /// Stage 1 of [`Self::compute_forces`]: rebuilds the Verlet lists if some sphere or wall has
    /// moved more than half the skin since the last build, and the near lists if it has moved
    /// more than half their margin since theirs.
    ///
    /// Two levels: the Verlet lists (pairs within the skin) are costly to build (a cell search
    /// and the merge of the histories) and last long when the skin is wide; the near lists keep
    /// only their pairs within `near_fraction × skin` of touching (and every touching or bonded
    /// pair), found by a pass over the Verlet lists, and the kernels visit only those. A pair
    /// left out cannot touch before the next near build, so the kernel would have returned
    /// nothing for it: the results are those of visiting every pair, bit for bit.
    pub fn update_lists(&mut self) {
        if self.blocks.drifted(&self.block_work) {
            self.blocks.threads = 0;
        }
        // The bodies' bound decides only when it asks for no build, which the exact test would
        // then not ask for either (it is never larger): the builds are the exact test's.
        let m = match self.moved_bound() {
            Some(m) if !self.needs_rebuild(&m) && self.near_fits(&m) => m,
            _ => {
                self.stats.exact_tests += 1;
                self.moved()
            }
        };
        if self.needs_rebuild(&m) {
            self.rebuild_lists();
        }
        if !self.near_fits(&m) {
            // Near lists that ran out before the Verlet lists, by the spheres' and walls' moves
            // (not rebuilt with them, nor wider than a setting narrowed by hand): did they pay
            // for their build?
            let ran_out = self.near_built_for_lists()
                && self.near_built.is_finite()
                && self.near_built <= self.near_margin();
            if ran_out {
                let (ss, sw) = (&self.contacts, &self.wall_contacts);
                let all = (ss.len() + sw.len()) as f64;
                let saved = all - (ss.near_len() + sw.near_len()) as f64;
                let lasted = self.step.saturating_sub(self.near_step) as f64;
                if lasted * saved < self.near_payback * all {
                    self.near_all = true;
                }
            }
            self.build_near();
        }
    }

    /// What the sphere–sphere near list holds now.
    pub fn near_lists(&self) -> NearLists {
        NearLists {
            pairs: self.contacts.near_len(),
            candidates: self.contacts.len(),
            margin: self.near_built,
            all_until_rebuild: self.near_all,
        }
    }

    /// Stage 2 of [`Self::compute_forces`]: sphere–sphere contacts, in parallel; each writes
    /// only its own entry, and adds it to the sums of its spheres as it is made.
    ///
    /// Each sphere's sum adds its contributions in list order, from zero, empty slots skipped,
    /// which makes it the same on any number of threads. The list is cut into one run per
    /// thread ([`Blocks`]); each thread evaluates its run in order and adds every contribution
    /// to the spheres of its own block at once, while it is still in registers; for the spheres
    /// with a candidate in an earlier block's run (none on one thread) it keeps them in its
    /// block's spills, which [`Self::sum_forces`] adds block after block. The same additions in
    /// the same order as the gather of every sphere: bit-identical sums, without reading the
    /// output slots back. That read was the gather's cost: on bench scenario A a sphere has 16.5
    /// index entries, of which 2.8 are live, each a 112 B slot (88 B since) at a scattered place
    /// in an 18 MB array, and the sums were 39 % of the 1-thread step.
    pub fn sphere_forces(&mut self) {
        self.check_near();
        self.check_index();
        let tag = self.touch_tag();
        if !self.touched.is_for(tag) {
            let (ss, sw) = (&self.contacts, &self.wall_contacts);
            self.touched.find(
                tag,
                self.state.spheres.len(),
                (&ss.pairs, ss.near_pairs()),
                (&sw.pairs, sw.near_pairs()),
                &self.bonds.pairs,
            );
        }
        // Only the touched sums are zeroed when the others still hold the +0 of a zeroing for
        // the same lists: nothing but the kernels over these lists, the bonds (touched) and
        // the gather (+0 for them) has written a sum since.
        let sparse = self.touched.sparse && self.zeroed_for == Some(tag);
        self.zeroed_for = Some(tag);
        let dt = self.params.dt;
        let materials = &self.materials;
        let live = &mut self.index.ss_live;
        let blocks = &self.blocks;
        let (kin, force, torque) = Kin::with_sums(&mut self.state);
        if sparse {
            for &s in &self.touched.spheres {
                force[s as usize] = Vec3::zeros();
                torque[s as usize] = Vec3::zeros();
            }
        } else {
            force.fill(Vec3::zeros());
            torque.fill(Vec3::zeros());
        }
        // Room for the most each block can spill, and half as much again: the blocks are cut
        // anew at every near build, and the room they need moves with the cut (on scenario P,
        // room for just the most each plan needed reallocated once in 600 steps). A world's
        // clone has its spills without room.
        let room = &blocks.spill_room;
        self.spills.resize_with(room.len(), Vec::new);
        for (v, &r) in self.spills.iter_mut().zip(room) {
            v.clear();
            if v.capacity() < r {
                v.reserve(r + r / 2);
            }
        }
        let sums = Sums {
            lo: 0,
            force,
            torque,
            boundary: &blocks.boundary,
            spills: &mut self.spills,
        };
        let work = &mut self.block_work;
        work.clear();
        work.resize(blocks.planned.len(), 0);
        // One kernel for plain laws and one for any law (`contact::update_for`), each compiled
        // for AVX and for any processor (`wide`), each with its closures written out so that
        // all are inlined into their loops: a closure shared by two calls was left out of line
        // (perf: 4.8 % of a mini shear run in it). Plain laws with the AVX copies take the
        // kernel in lanes instead (`lanes::PlainSpheres`, the same bits).
        macro_rules! evaluate_with {
            ($wide:literal, $kernel:expr) => {
                self.contacts.evaluate_blocks::<$wide, _, _>(
                    live,
                    blocks.ss_runs(),
                    sums,
                    work,
                    $kernel,
                    |sums, (i, j), c| {
                        sums.add(i as usize, c.force, &c.torque1);
                        sums.add(j as usize, -c.force, &c.torque2);
                    },
                )
            };
        }
        macro_rules! evaluate {
            ($plain:literal, $wide:literal) => {
                evaluate_with!(
                    $wide,
                    pairwise(|(i, j), g, s| {
                        sphere_sphere::<$plain>(&kin, materials, i as usize, j as usize, g, s, dt)
                    })
                )
            };
        }
        if let Some(lanes) = PlainSpheres::for_step(&kin, materials, dt) {
            evaluate_with!(true, lanes);
        } else {
            for_each_kernel!(materials, evaluate);
        }
        self.scattered = Scattered::Spheres;
    }

    /// Stage 3 of [`Self::compute_forces`]: sphere–wall contacts, added to the sums as
    /// [`Self::sphere_forces`] adds the sphere pairs (after them, as the gather adds them).
    pub fn wall_forces(&mut self) {
        self.check_near();
        self.check_index();
        let dt = self.params.dt;
        let materials = &self.materials;
        let walls = &self.walls;
        let live = &mut self.index.sw_live;
        if self.scattered == Scattered::Spheres {
            let blocks = &self.blocks;
            let (kin, force, torque) = Kin::with_sums(&mut self.state);
            let sums = Sums {
                lo: 0,
                force,
                torque,
                boundary: &blocks.boundary,
                spills: &mut self.spills,
            };
            // One kernel for each case, each inlined into its loop (see `sphere_forces`).
            macro_rules! evaluate {
                ($plain:literal, $wide:literal) => {
                    self.wall_contacts.evaluate_blocks::<$wide, _, _>(
                        live,
                        blocks.sw_runs(),
                        sums,
                        &mut self.block_work,
                        pairwise(|(s, w), g, sp| {
                            let wall = &walls[w as usize];
                            sphere_wall::<$plain>(&kin, materials, wall, s as usize, g, sp, dt)
                        }),
                        |sums, (s, _), c| sums.add(s as usize, c.force, &c.torque1),
                    )
                };
            }
            for_each_kernel!(materials, evaluate);
            self.scattered = Scattered::SpheresAndWalls;
        } else {
            let kin = Kin::of(&self.state);
            self.wall_contacts.evaluate::<false, _>(
                live,
                pairwise(|(s, w), g, sp| {
                    sphere_wall::<false>(&kin, materials, &walls[w as usize], s as usize, g, sp, dt)
                }),
            );
            self.scattered = Scattered::None;
        }
    }

    /// Stage 4 of [`Self::compute_forces`]: fibre bonds; a bond that broke this step leaves an
    /// ordinary contact behind.
    pub fn bond_forces(&mut self) {
        let dt = self.params.dt;
        let kin = Kin::of(&self.state);
        {
            let Bonds {
                params,
                pairs,
                state,
                out,
            } = &mut self.bonds;
            let params = &*params;
            pairs
                .par_iter()
                .zip(state.par_iter_mut())
                .zip(out.par_iter_mut())
                .with_min_len(grain::PAIRS)
                .for_each(|((&(i, j), b), o)| {
                    *o = if b.intact {
                        bond_force(&kin, params, b, i as usize, j as usize, dt).unwrap_or_default()
                    } else {
                        Contribution::default()
                    };
                });
        }
        if self.bonds.params.tensile_strength.is_some() || self.bonds.params.cohesion.is_some() {
            for (p, b) in self.bonds.pairs.iter().zip(&self.bonds.state) {
                if !b.intact {
                    if let Ok(k) = self.contacts.pairs.binary_search(p) {
                        self.contacts.set_bond(k, None);
                    }
                }
            }
        }
    }

    /// True when the per-sphere sums are, bit for bit, what a gather of every sphere's
    /// contributions in list order gives (the check of the sums the kernels make, see
    /// [`Self::sphere_forces`], which zero only the touched spheres' sums while the others hold
    /// +0: a stale sum fails it). Valid between
    /// [`Self::compute_forces`] and [`Self::integrate`].
    pub fn sums_agree(&self) -> bool {
        let mut sp = self.state.spheres.clone();
        Self::gather(
            &mut sp,
            &self.index,
            &self.contacts.out,
            &self.wall_contacts.out,
            &self.bonds.out,
        );
        let bits = |v: &[Vec3]| -> Vec<[u64; 3]> {
            v.iter()
                .map(|x| [x.x.to_bits(), x.y.to_bits(), x.z.to_bits()])
                .collect()
        };
        bits(&sp.force) == bits(&self.state.spheres.force)
            && bits(&sp.torque) == bits(&self.state.spheres.torque)
    }

    /// Heap bytes of the bodies' snapshots at the builds and of the touched spheres
    /// ([`reach`], [`touched`]).
    pub fn workspace_bytes(&self) -> usize {
        self.reach_verlet.bytes() + self.reach_near.bytes() + self.touched.bytes()
    }

    /// Spheres whose sums are added from the blocks' spills rather than in the kernels (the
    /// boundary spheres of [`Blocks`]), of all, as planned for the last step's thread count.
    pub fn boundary_spheres(&self) -> (usize, usize) {
        (self.blocks.boundary_list.len(), self.state.spheres.len())
    }

    /// The kernel work ([`Blocks::work`]) each thread's block did in the last step, one
    /// entry per block.
    pub fn block_work(&self) -> &[u64] {
        &self.block_work
    }

    /// The contact point of spheres `i` and `j` at the current positions, as the kernels place
    /// it (the middle of the overlap on the line of centres). Not stored with the contributions:
    /// it is read rarely, and the kernels' stores are what a step costs.
    pub fn sphere_contact_point(&self, i: usize, j: usize) -> Vec3 {
        let sp = &self.state.spheres;
        let (xi, ri) = (sp.pos[i], sp.radius[i]);
        let d = sp.pos[j] - xi;
        let dist = d.norm_squared().sqrt();
        point_of(&xi, &(d / dist), ri, ri + sp.radius[j] - dist)
    }

    /// The contact point of sphere `s` and wall `w` at the current positions, as the kernels
    /// place it; `None` when the sphere is beyond the wall's reach.
    pub fn wall_contact_point(&self, s: usize, w: usize) -> Option<Vec3> {
        let sp = &self.state.spheres;
        let (x, r) = (sp.pos[s], sp.radius[s]);
        let geo = self.walls[w].geometry(&x, r, 0.0)?;
        Some(point_of(&x, &geo.normal, r, geo.overlap))
    }

    /// Fibre bonds still intact, of all bonds.
    pub fn bonds_intact(&self) -> (usize, usize) {
        let st = &self.bonds.state;
        (st.iter().filter(|b| b.intact).count(), st.len())
    }

    /// Stage 5 of [`Self::compute_forces`]: sums per sphere, per body and per wall, and the
    /// walls' (servo) velocities.
    pub fn sum_forces(&mut self) {
        self.accumulate();
        for w in &mut self.walls {
            w.update_velocity();
        }
    }

    /// The per-body integration settings of this world: from its parameters, and whether
    /// spheres turn ([`Self::sphere_orientation`]).
    fn integration(&self) -> integrate::Settings {
        let p = &self.params;
        integrate::Settings {
            dt: p.dt,
            gravity: p.gravity,
            damping: p.damping,
            rotation: p.rotation,
            turn_spheres: self.sphere_orientation,
        }
    }

    /// Second half of a step: moves bodies and walls to the next time.
    pub fn integrate(&mut self) {
        let dt = self.params.dt;
        let settings = self.integration();
        integrate::advance_all(&settings, &mut self.state.bodies, &mut self.stats.kinetic);
        for w in &mut self.walls {
            w.advance(dt);
        }
        self.place_members();
        self.time += dt;
        self.step += 1;
        // Right after the placing, so the bound covers the positions the next test would read.
        let b = &self.state.bodies;
        self.reach_bound = reach::bound(
            b,
            self.state.spheres.len(),
            &self.reach_verlet,
            &self.reach_near,
        )
        .map(|m| ((self.step, self.stats.rebuilds, self.stats.near_builds), m));
    }

    /// The bare sphere–sphere contact kernel over the current list (no rebuild, no sums, no
    /// integration): the floor against which a full step is measured.
    pub fn contact_kernel_only(&mut self) {
        let dt = self.params.dt;
        self.check_near();
        self.check_index();
        let kin = Kin::of(&self.state);
        let materials = &self.materials;
        let live = &mut self.index.ss_live;
        sphere_contacts(&kin, materials, &mut self.contacts, live, dt);
    }

    /// Re-indexes the lists if they were changed without a rebuild (set by hand), so the index
    /// and the live flags always describe the current lists and output slots.
    fn check_index(&mut self) {
        let n = self.state.spheres.len();
        let ix = &self.index;
        if ix.ss_start.len() != n + 1
            || ix.ss.len() != 2 * self.contacts.len()
            || ix.sw.len() != self.wall_contacts.len()
            || ix.bd.len() != 2 * self.bonds.pairs.len()
            || ix.ss_live.len() != self.contacts.len()
            || ix.sw_live.len() != self.wall_contacts.len()
        {
            self.index.rebuild(
                n,
                &self.contacts.pairs,
                &self.wall_contacts.pairs,
                &self.bonds.pairs,
            );
            self.index
                .refresh_live(&self.contacts.out, &self.wall_contacts.out);
            self.blocks.threads = 0;
        }
        let threads = rayon::current_num_threads();
        if self.blocks.threads != threads {
            self.blocks
                .replan(threads, n, &self.contacts, &self.wall_contacts);
            self.stats.block_plans += 1;
            // Sums the kernels made this step belong to the old blocks (lists changed by hand
            // or another thread count mid-step): gather them all instead.
            self.scattered = Scattered::None;
        }
    }

    /// The state of the lists a [`touched::Touched`] describes.
    fn touch_tag(&self) -> touched::Tag {
        (
            self.stats.rebuilds,
            self.stats.near_builds,
            self.state.spheres.len(),
            self.bonds.pairs.len(),
        )
    }

    /// Sums contact contributions per sphere, then per body, in a fixed order.
    fn accumulate(&mut self) {
        self.check_index();
        let sp = &mut self.state.spheres;
        let ix = &self.index;
        let (cout, wout, bout) = (&self.contacts.out, &self.wall_contacts.out, &self.bonds.out);
        if std::mem::take(&mut self.scattered) == Scattered::SpheresAndWalls {
            // The kernels have added the sphere and wall contributions of all but the boundary
            // spheres, and kept those in their blocks' spills, in the order made: added here
            // block after block, which is list order (see `Blocks`). The bonds come last for
            // all, in list order, as the gather adds them.
            for v in &mut self.spills {
                for e in v.drain(..) {
                    let s = e.sphere as usize;
                    sp.force[s] += e.force;
                    sp.torque[s] += e.torque;
                }
            }
            for (&(i, j), o) in self.bonds.pairs.iter().zip(bout) {
                let (i, j) = (i as usize, j as usize);
                add_entry(&mut sp.force[i], &mut sp.torque[i], o, 0);
                add_entry(&mut sp.force[j], &mut sp.torque[j], o, 1);
            }
        } else {
            Self::gather(sp, ix, cout, wout, bout);
        }
        for w in &mut self.walls {
            w.force = Vec3::zeros();
            w.moment = Vec3::zeros();
        }
        // The live flags say which slots are not empty without reading them.
        for ((&(_, w), o), &live) in self
            .wall_contacts
            .pairs
            .iter()
            .zip(&self.wall_contacts.out)
            .zip(&ix.sw_live)
        {
            if !live {
                continue;
            }
            let wall = &mut self.walls[w as usize];
            wall.force -= o.force;
            wall.moment += o.torque2;
        }
        Self::body_sums(&mut self.state.bodies, sp, &self.external);
    }

    /// Each body's force and moment about its centre from its members' sums, in member order,
    /// then the external loads. (Adding only the touched members of a clump, the others holding
    /// +0, gives the same bits but measured no faster on bench scenario P: 258–291 µs a step
    /// against 228–271 µs, 1 thread.)
    fn body_sums(
        bd: &mut crate::engine::state::Bodies,
        sp: &crate::engine::state::Spheres,
        external: &[(u32, Vec3, Vec3)],
    ) {
        let (spos, sforce, storque) = (&sp.pos, &sp.force, &sp.torque);
        bd.force
            .par_iter_mut()
            .zip(bd.torque.par_iter_mut())
            .zip(bd.members.par_iter())
            .zip(bd.pos.par_iter())
            .with_min_len(grain::BODIES)
            .for_each(|(((f, t), &(first, n)), x)| {
                if n == 1 {
                    *f = sforce[first as usize];
                    *t = storque[first as usize];
                    return;
                }
                let mut fs = Vec3::zeros();
                let mut ts = Vec3::zeros();
                for s in first as usize..(first + n) as usize {
                    fs += sforce[s];
                    ts += (spos[s] - x).cross(&sforce[s]) + storque[s];
                }
                *f = fs;
                *t = ts;
            });
        for &(b, f, m) in external {
            bd.force[b as usize] += f;
            bd.torque[b as usize] += m;
        }
    }

    /// The per-sphere sums gathered from the output slots, in parallel over spheres.
    fn gather(
        sp: &mut crate::engine::state::Spheres,
        ix: &SphereIndex,
        cout: &[Contribution],
        wout: &[Contribution],
        bout: &[Contribution],
    ) {
        sp.force
            .par_iter_mut()
            .zip(sp.torque.par_iter_mut())
            .enumerate()
            .with_min_len(grain::PAIRS)
            .for_each(|(s, (f, t))| (*f, *t) = gathered_sum(ix, cout, wout, bout, s));
    }

    /// Moves every sphere with its body: `x_s = X + q·local`, `v_s = V + ω × (q·local)`
    /// (see [`place`]).
    fn place_members(&mut self) {
        place::place_all(&self.state.bodies, &mut self.state.spheres);
    }

    /// Kinetic energy of the last integrated step, with velocities synchronised with the positions
    /// the forces were computed at (`v(n) = v(n−½) + ½dt·a(n)`, the velocity-Verlet velocity).
    /// Valid after [`Self::integrate`]; refers to the time before it.
    pub fn kinetic_energy(&self) -> f64 {
        self.stats
            .kinetic
            .iter()
            .map(|k| k.translational + k.rotational)
            .sum()
    }

    /// Elastic energy stored in all contact springs at the last step.
    pub fn elastic_energy(&self) -> f64 {
        let a: f64 = self.contacts.out.iter().map(|o| o.energy).sum();
        let b: f64 = self.wall_contacts.out.iter().map(|o| o.energy).sum();
        let c: f64 = self.bonds.out.iter().map(|o| o.energy).sum();
        a + b + c
    }

    /// Gravitational potential energy `−Σ m g·x` (zero at the origin) at the current positions.
    pub fn potential_energy(&self) -> f64 {
        let g = self.params.gravity;
        self.state
            .bodies
            .pos
            .iter()
            .zip(&self.state.bodies.mass)
            .map(|(x, m)| -m * g.dot(x))
            .sum()
    }

    /// Kinetic energy at the current time, between [`Self::compute_forces`] and
    /// [`Self::integrate`]: the half-step velocities are advanced by half a step with the damped
    /// accelerations the integrator is about to use (so it matches [`Self::kinetic_energy`]).
    pub fn kinetic_energy_now(&self) -> f64 {
        (0..self.state.bodies.len())
            .map(|k| {
                let (e, _, _) = self.trial_advance(k);
                e.translational + e.rotational
            })
            .sum()
    }

    /// Body `k`'s update of the coming [`Self::integrate`], done on a copy (the world is not
    /// changed): its kinetic energy at the current time and its velocity and angular velocity at
    /// the next half step. Valid between [`Self::compute_forces`] and [`Self::integrate`].
    pub fn trial_advance(&self, k: usize) -> (KineticEnergy, Vec3, Vec3) {
        let b = &self.state.bodies;
        let (mut x, mut v, mut w, mut l, mut q) =
            (b.pos[k], b.vel[k], b.omega[k], b.ang_mom[k], b.ori[k]);
        let e = integrate::advance_body(
            &self.integration(),
            b.mass[k],
            &b.inertia[k],
            b.aspherical[k],
            b.blocked[k],
            &b.force[k],
            &b.torque[k],
            &mut x,
            &mut v,
            &mut w,
            &mut l,
            &mut q,
        );
        (e, v, w)
    }

    /// Replaces the material table (e.g. friction switched on after a frictionless assembly).
    /// Existing contacts keep the stiffnesses fixed at their birth and take the new law's
    /// friction coefficient (a contact's μ is always its law's); the shear springs are capped by
    /// the new μ on the next step.
    pub fn set_materials(&mut self, materials: MaterialTable) {
        self.materials = materials;
    }

    /// Number of sphere–sphere contacts currently touching.
    pub fn contact_count(&self) -> usize {
        self.contacts.active()
    }

    /// Coordination number `Z = 2·N_c / N_b`, with `N_c` the number of pairs of *bodies* in contact
    /// (several sphere contacts between the same two clumps count once) and `N_b` the number of
    /// bodies. Wall contacts are not counted.
    pub fn coordination(&self) -> f64 {
        let nb = self.state.bodies.len();
        if nb == 0 {
            return 0.0;
        }
        let body = &self.state.spheres.body;
        let mut bp: Vec<(u32, u32)> = self
            .contacts
            .pairs
            .iter()
            .zip(self.contacts.gates())
            .filter(|(_, g)| g.active)
            .map(|(&(i, j), _)| {
                let (a, b) = (body[i as usize], body[j as usize]);
                (a.min(b), a.max(b))
            })
            .collect();
        bp.sort_unstable();
        bp.dedup();
        2.0 * bp.len() as f64 / nb as f64
    }
}

/// Adds the contribution `o` to a sphere's sums as its index entry `e` says: the force and
/// `torque1` for the pair's first sphere (`e` even), minus the force and `torque2` for its second.
#[inline(always)]
fn add_entry(fs: &mut Vec3, ts: &mut Vec3, o: &Contribution, e: u32) {
    if e & 1 == 0 {
        *fs += o.force;
        *ts += o.torque1;
    } else {
        *fs -= o.force;
        *ts += o.torque2;
    }
}

/// What the gate test of a sphere pair finds (see [`GateTest::of`]).
pub(super) struct GateTest {
    /// The linear contact acts between the two spheres (false only for a bonded pair whose
    /// bond has no linear part).
    pub acts: bool,
    /// The pair touches: the contact acts, and its normal spring may pull or the spheres are
    /// closer than the sum of their radii less the reference overlap.
    pub touch: bool,
    /// The bond's reference overlap (0 for an ordinary pair).
    pub reference: f64,
    /// The normal spring may pull (a bonded pair's bilateral linear part).
    pub tension: bool,
}

impl GateTest {
    /// The gate test of spheres `i` and `j` with the pair's gate `gate`, its outcome computed
    /// without a branch on it (the lanes' loop, [`super::lanes`], takes it so).
    #[inline(always)]
    pub fn of(k: &Kin, i: usize, j: usize, gate: &Gate) -> Self {
        let d = k.pos[j] - k.pos[i];
        let dist_sq = d.norm_squared();
        let sum = k.radius[i] + k.radius[j];
        let (acts, (reference, tension)) = match gate.part {
            None => (true, (0.0, false)),
            Some(part) => match part.contact_terms(gate.reference) {
                Some(terms) => (true, terms),
                None => (false, (0.0, false)),
            },
        };
        // Not "at or beyond the reach": a NaN distance counts as touching, as it always has.
        #[allow(clippy::neg_cmp_op_on_partial_ord)]
        let close = !(dist_sq >= (sum - reference) * (sum - reference));
        GateTest {
            acts,
            touch: acts & (tension | close),
            reference,
            tension,
        }
    }
}

/// The gate test of a sphere pair (see [`sphere_sphere`]): `None` when the pair does not touch
/// (its gate then cleared, unless the pair is bonded with no linear part, which leaves the gate
/// alone), else the pair's `(reference overlap, may pull)`.
#[inline(always)]
fn sphere_gate(k: &Kin, i: usize, j: usize, gate: &mut Gate) -> Option<(f64, bool)> {
    let t = GateTest::of(k, i, j, gate);
    if !t.touch {
        if t.acts {
            gate.leave();
        }
        return None;
    }
    Some((t.reference, t.tension))
}

/// One sphere pair: the gate `gate` (whether the pair touched, its bond) decides whether the
/// pair touches ([`sphere_gate`]); the `springs` are read and written only if it does or did.
#[inline(always)]
pub(super) fn sphere_sphere<const PLAIN: bool>(
    k: &Kin,
    m: &MaterialTable,
    i: usize,
    j: usize,
    gate: &mut Gate,
    springs: Springs,
    dt: f64,
) -> Option<Contribution> {
    let (reference, tension) = sphere_gate(k, i, j, gate)?;
    let (xi, xj) = (k.pos[i], k.pos[j]);
    let (ri, rj) = (k.radius[i], k.radius[j]);
    let d = xj - xi;
    let dist_sq = d.norm_squared();
    let sum = ri + rj;
    let dist = dist_sq.sqrt();
    let overlap = sum - dist;
    let n = d / dist;
    let c = point_of(&xi, &n, ri, overlap);
    let (bi, bj) = (k.body[i] as usize, k.body[j] as usize);
    let (wi, wj) = (k.omega[bi], k.omega[bj]);
    let ci = c - xi;
    let cj = c - xj;
    let rel_vel = (k.vel[j] + wj.cross(&cj)) - (k.vel[i] + wi.cross(&ci));
    let law = m
        .law(k.material[i], k.material[j])
        .expect("material pair validated at set-up");
    let g = Geometry {
        normal: n,
        overlap: overlap - reference,
        rel_vel,
        omega_sum: wi + wj,
        rel_omega: wj - wi,
        tension,
        mass: if !PLAIN && law.damping.is_some() {
            let (mi, mj) = (k.mass[bi], k.mass[bj]);
            mi * mj / (mi + mj)
        } else {
            0.0
        },
    };
    let f = contact::update_for::<PLAIN>(law, !gate.active, springs, &g, dt, ri, Some(rj));
    gate.active = true;
    Some(Contribution {
        force: f.force,
        torque1: ci.cross(&f.force) + f.moment,
        torque2: -cj.cross(&f.force) - f.moment,
        fn_mag: f.fn_mag,
        energy: f.energy,
    })
}

/// Sphere `s`'s force and torque gathered from the output slots, in list order: sphere pairs,
/// then walls, then bonds (a serial pass over the three lists adds in this order too). A slot is skipped when empty (its live flag says so without
/// reading it).
#[inline]
fn gathered_sum(
    ix: &SphereIndex,
    cout: &[Contribution],
    wout: &[Contribution],
    bout: &[Contribution],
    s: usize,
) -> (Vec3, Vec3) {
    let mut fs = Vec3::zeros();
    let mut ts = Vec3::zeros();
    for &e in &ix.ss[ix.ss_start[s] as usize..ix.ss_start[s + 1] as usize] {
        if !ix.ss_live[(e >> 1) as usize] {
            continue;
        }
        add_entry(&mut fs, &mut ts, &cout[(e >> 1) as usize], e);
    }
    for &k in &ix.sw[ix.sw_start[s] as usize..ix.sw_start[s + 1] as usize] {
        if !ix.sw_live[k as usize] {
            continue;
        }
        let o = &wout[k as usize];
        fs += o.force;
        ts += o.torque1;
    }
    for &e in &ix.bd[ix.bd_start[s] as usize..ix.bd_start[s + 1] as usize] {
        add_entry(&mut fs, &mut ts, &bout[(e >> 1) as usize], e);
    }
    (fs, ts)
}

/// The contact point of a sphere at `x` of radius `r` whose surface overlaps another's (or a
/// wall's) by `overlap` along the unit normal `n` (from the sphere towards the other): the
/// middle of the overlap on the line of centres.
#[inline(always)]
fn point_of(x: &Vec3, n: &Vec3, r: f64, overlap: f64) -> Vec3 {
    x + n * (r - 0.5 * overlap)
}

/// One sphere and a wall; as [`sphere_sphere`], the `springs` are read and written only if the
/// sphere touches the wall or did (`gate.active`).
#[inline(always)]
fn sphere_wall<const PLAIN: bool>(
    k: &Kin,
    m: &MaterialTable,
    wall: &Wall,
    s: usize,
    gate: &mut Gate,
    springs: Springs,
    dt: f64,
) -> Option<Contribution> {
    let (x, r) = (k.pos[s], k.radius[s]);
    let Some(geo) = wall.geometry(&x, r, 0.0).filter(|g| g.overlap > 0.0) else {
        gate.leave();
        return None;
    };
    let n = geo.normal;
    let c = point_of(&x, &n, r, geo.overlap);
    let b = k.body[s] as usize;
    let w = k.omega[b];
    let cs = c - x;
    let rel_vel = wall.vel - (k.vel[s] + w.cross(&cs));
    let law = m
        .law(k.material[s], wall.material)
        .expect("material pair validated at set-up");
    let g = Geometry {
        normal: n,
        overlap: geo.overlap,
        rel_vel,
        omega_sum: w,
        rel_omega: -w,
        tension: false,
        mass: k.mass[b],
    };
    let f = contact::update_for::<PLAIN>(law, !gate.active, springs, &g, dt, r, None);
    gate.active = true;
    Some(Contribution {
        force: f.force,
        torque1: cs.cross(&f.force) + f.moment,
        torque2: -(c - wall.reference()).cross(&f.force) - f.moment,
        fn_mag: f.fn_mag,
        energy: f.energy,
    })
}

#[inline]
fn bond_force(
    k: &Kin,
    p: &BondParams,
    b: &mut BondState,
    i: usize,
    j: usize,
    dt: f64,
) -> Option<Contribution> {
    let (xi, xj) = (k.pos[i], k.pos[j]);
    let (ri, rj) = (k.radius[i], k.radius[j]);
    let d = xj - xi;
    let dist = d.norm();
    if dist == 0.0 {
        return None;
    }
    let n = d / dist;
    let overlap = ri + rj - dist;
    let c = point_of(&xi, &n, ri, overlap);
    let (wi, wj) = (k.omega[k.body[i] as usize], k.omega[k.body[j] as usize]);
    let (ci, cj) = (c - xi, c - xj);
    let rel_vel = (k.vel[j] + wj.cross(&cj)) - (k.vel[i] + wi.cross(&ci));
    let kin = pbond::BondKinematics {
        normal: n,
        rel_vel,
        omega1: wi,
        omega2: wj,
    };
    let f = pbond::update(p, b, &kin, dt)?;
    Some(Contribution {
        force: f.force,
        torque1: ci.cross(&f.force) + f.moment,
        torque2: -cj.cross(&f.force) - f.moment,
        fn_mag: b.f_n,
        energy: f.energy,
    })
}
