# Common part of the sandrubber cross-check scripts for YADE 2023.02a (`yade -n -x <case>.py state.json`).
#
# Reads `state.json` written by `sandrubber crosscheck` (format in reference/README.md), builds the
# identical initial state, runs it with the same time step and records the same probes into
# `yade_history.csv` (columns `step,time_s,<probes>`, numbers as %.17g), plus a ParaView series
# (`series.pvd` + `vtk/spheres_NNNNNN.vtu`, plain XML, physical time) and `yade_checks.json`
# (the stiffnesses YADE actually gave each contact type, against ours).
#
# How our laws map onto YADE (the numbers come precomputed in state.json["yade"], see
# src/harness/yade_map.rs): "Method A" -- the stiffness is produced by Ip2_FrictMat_FrictMat_FrictPhys
# itself from `young` and `poisson` (= 1/kappa), in the same step the contact first acts; friction
# angles per material pair through MatchMaker; planes are single large facets (Ig2_Facet_Sphere_ScGeom
# puts the contact point mid-overlap, as we do); Ig2_Sphere_Sphere_ScGeom(avoidGranularRatcheting=False)
# so the relative velocity is taken at the contact point (YADE.md section 1).
#
# Every probe is read by a PyRunner placed between InteractionLoop and NewtonIntegrator, i.e. at the
# positions and forces of step n with the half-step velocities v(n-1/2), as in our engine.

import json
import math
import os
import sys
import time

from yade import *  # noqa: F401,F403  (O, the engines and functors, FrictMat, MatchMaker)
from yade import utils
from yade.minieigenHP import Matrix3, Quaternion, Vector3

FORMAT = "sandrubber-state/1"

def sign(x):
    return 1.0 if x > 0 else (-1.0 if x < 0 else 0.0)


def fail(msg):
    sys.stderr.write("sandrubber_yade: error: %s\n" % msg)
    sys.stderr.flush()
    sys.exit(3)


def load_state(path):
    try:
        with open(path) as f:
            st = json.load(f)
    except (OSError, ValueError) as e:
        fail("cannot read %s: %s" % (path, e))
    if st.get("format") != FORMAT:
        fail("%s: expected format %s, got %r" % (path, FORMAT, st.get("format")))
    if st.get("yade") is None:
        fail("the case cannot be mapped onto YADE: %s" % st.get("yade_unmapped"))
    return st


def v3(a):
    return Vector3(float(a[0]), float(a[1]), float(a[2]))


def quat_wxyz(q):
    """(w, x, y, z) of a minieigen Quaternion (whose indexing is x, y, z, w)."""
    return (q[3], q[0], q[1], q[2])


def ball_slab_volume(cz, r, z0, z1):
    a = max(z0 - cz, -r)
    b = min(z1 - cz, r)
    if b <= a:
        return 0.0
    return math.pi * (r * r * (b - a) - (b * b * b - a * a * a) / 3.0)


def our_law(pair, r1, r2):
    """kn, ks, mu of our law `pair` (state.json) at contact birth; r2 None for a wall
    (src/physics/contact/normal_linear.rs)."""
    n, t = pair["normal"], pair["tangential"]
    if n["model"] == "linear_fixed":
        kn = n["kn"]
    elif n["rule"] == "yade":
        kn = n["e_star"] * r1 if r2 is None else 2.0 * n["e_star"] * r1 * r2 / (r1 + r2)
    else:
        kn = math.pi * r1 * n["e_star"] if r2 is None else math.pi * min(r1, r2) ** 2 * n["e_star"] / (r1 + r2)
    return kn, kn / t["kappa"], t["mu"]


def sum_of_members(members, centre):
    """What Clump::updateProperties(discretization=0) sums for spheres: volume, volume-weighted
    centre and the tensor sum_k [2/5 v_k r_k^2 1 + v_k (|a|^2 1 - a a^T)] about `centre`,
    a = c_k - centre (YADE multiplies by the density afterwards)."""
    vol, first = 0.0, Vector3(0, 0, 0)
    ten = Matrix3.Zero
    for (p, r) in members:
        v = 4.0 / 3.0 * math.pi * r ** 3
        a = p - centre
        vol += v
        first += v * p
        ten = ten + Matrix3.Identity * (0.4 * v * r * r + v * a.dot(a)) - v * a.outer(a)
    return vol, first / vol, ten


def steering_ghosts(c, members):
    """Extra clump members (centre, radius) that make YADE's sum-of-members centre and principal
    axes those of our union, so that our exact mass and inertia can be imposed on YADE's clump.

    YADE's clump frame is the centre and principal frame of the sum of its member spheres, overlaps
    counted twice; for a clump without symmetry that is not the union's (case 5, clump A: the
    centre 10 um = 1 % of the radius off, off-diagonal terms 0.4 % of the trace in our frame).
    Ghost spheres are clump members only while Clump::updateProperties runs (appendClumped); they
    are then erased, which leaves the clump's centre, frame and member offsets as they are. One
    ghost of the clump's summed volume at the mirror image of YADE's centre about ours moves the
    centre onto ours; pairs of ghosts symmetric about our centre (no first moment), along
    diagonals of our principal frame, cancel the off-diagonal terms of the summed tensor in our
    frame, and pairs along our axes make it diag(2, 3, 4)·tau, well separated, so that YADE's
    eigen-solver returns our axes to round-off.
    Empty when YADE's own frame is already ours (symmetric clumps: case 4 is not changed)."""
    pts = [(Vector3(s["x"], s["y"], s["z"]), s["r"]) for s in members]
    cc = v3(c["centre"])
    vol, cy, ten = sum_of_members(pts, cc)
    w, x, y, z = c["orientation"]
    rot = Quaternion(float(w), float(x), float(y), float(z)).toRotationMatrix()  # ours -> global
    size = max((p - cc).norm() + r for (p, r) in pts)
    ib = rot.transpose() * ten * rot
    off = max(abs(ib[i, j]) for i in range(3) for j in range(3) if i != j)
    if (cy - cc).norm() <= 1e-13 * size and off <= 1e-13 * (ib[0, 0] + ib[1, 1] + ib[2, 2]):
        return []
    ghosts = []
    d = cc - cy
    if d.norm() > 0:
        ghosts.append((cc + d, (3.0 * vol / (4.0 * math.pi)) ** (1.0 / 3.0)))

    def pair(e_ours, beta):
        """Two ghosts at cc +- size*e (e unit, our frame) adding beta (1 - e e^T) + isotropic."""
        u = beta / (2.0 * size * size)
        r = (3.0 * u / (4.0 * math.pi)) ** (1.0 / 3.0)
        e = rot * e_ours
        return [(cc + size * e, r), (cc - size * e, r)]

    def tensor_ours(gs):
        _, _, t = sum_of_members(pts + gs, cc)
        return rot.transpose() * t * rot

    a = tensor_ours(ghosts)
    axes = [Vector3(1, 0, 0), Vector3(0, 1, 0), Vector3(0, 0, 1)]
    for (i, j) in ((0, 1), (0, 2), (1, 2)):
        if a[i, j] != 0.0:
            s = 1.0 if a[i, j] > 0 else -1.0
            ghosts += pair((axes[i] + s * axes[j]) / math.sqrt(2.0), 2.0 * abs(a[i, j]))
    a = tensor_ours(ghosts)
    dg = [a[k, k] for k in range(3)]
    tau = 3.0 * max(dg)
    t = [2.0 * tau - dg[0], 3.0 * tau - dg[1], 4.0 * tau - dg[2]]
    for k in range(3):
        gamma = 0.5 * (t[(k + 1) % 3] + t[(k + 2) % 3] - t[k])
        ghosts += pair(axes[k], gamma)
    return ghosts


class PlateServo:
    """The PI servo of a plate (state.json `servo`, src/harness/shear_case.rs, the law of
    src/scenario/shear/servo.rs): every `gain_every` steps kp = alpha/(sum kn . dt) over the plate's
    touching contacts; e = F_z - target; ki = kp/(integral_steps . dt); the integral of e clamped to
    +-v_max/ki; v_z = clamp(kp e + ki I, +-v_max). Called between InteractionLoop and
    NewtonIntegrator, which then moves the plate by v_z dt, as our engine does."""

    def __init__(self, sv, fid):
        self.sv = sv
        self.fid = fid
        self.kp = 0.0
        self.integral = 0.0
        self.count = 0

    def apply(self):
        sv, dt = self.sv, O.dt
        if self.count % sv["gain_every"] == 0 or self.kp == 0.0:
            k = 0.0
            for i in O.bodies[self.fid].intrs():
                if i.isReal and i.geom.penetrationDepth > 0:
                    k += i.phys.kn
            if k > 0.0:
                self.kp = sv["alpha"] / (k * dt)
            elif self.kp == 0.0:
                self.kp = float("inf")  # no contact yet: approach at the largest speed
        self.count += 1
        e = O.forces.f(self.fid, sync=True)[2] - sv["target"]
        vmax = sv["v_max"]
        if math.isinf(self.kp):
            v = -vmax
        else:
            ki = self.kp / (sv["integral_steps"] * dt)
            self.integral += e * dt
            lim = vmax / ki
            self.integral = min(max(self.integral, -lim), lim)
            v = min(max(self.kp * e + ki * self.integral, -vmax), vmax)
        O.bodies[self.fid].state.vel = Vector3(0.0, 0.0, v)


class Case:
    """The YADE scene of one state.json, and the recorder of its probes."""

    def __init__(self, st, rolling=None):
        self.st = st
        # Rolling resistance (PFC rrlinear) on the sphere contacts involving `rolling["materials"]`:
        # None for the plain frictional laws (see build).
        self.rolling = rolling
        self.rolling_stats = None
        self.rolling_done = set()  # (id1, id2, iterMadeReal) of the contacts already given our constants
        self.sphere_id = {}  # our sphere id -> YADE body id
        self.body_id = {}  # our body id -> YADE body id (sphere or clump)
        self.body_of = {}  # YADE id of a sphere -> our body id
        self.wall_id = {}  # our wall index -> YADE facet id
        self.radius = {}  # YADE sphere id -> radius
        self.material = {}  # YADE sphere id -> our material name
        self.wall_name = {}  # YADE facet id -> our wall name
        # All probes; the full-step velocities (vel_sync, omega_sync) are rebuilt from the step's
        # forces as NewtonIntegrator will use them (spherical bodies; NaN for clumps).
        self.probes = st["probes"]
        self.rows = []
        self.frames = []
        self.checked = set()
        self.seen = []
        self.worst = 0.0
        self.pair_count = (-1, 0, set())  # (step, contacts, touching body pairs) of the last count
        self.members = {}  # YADE clump id -> YADE ids of its (real) members
        self.ghosts = 0  # steering ghost members added to clumps (see steering_ghosts)
        self.clump_notes = 0
        self.build()

    # --- scene -------------------------------------------------------------------------------
    def build(self):
        st = self.st
        ym = st["yade"]
        O.reset()
        mat_ids = []
        self.bonded = bool(st.get("bonds"))
        own_angle = self.own_friction_angles(ym) if self.rolling is not None else None
        for k, m in enumerate(ym["materials"]):
            if self.rolling is not None:
                if self.bonded:
                    fail("rolling resistance and bonds together are not mapped")
                mat_ids.append(O.materials.append(self.rolling_material(m, own_angle[k])))
            elif self.bonded:
                # Fibres (YADE.md section 4): CohFrictMat with the moment law; the cohesion is only
                # set on the bonds (make_bonds), so other contacts stay frictional. One friction
                # angle per material (Ip2_CohFrictMat takes the smaller of the two).
                own = [a for (i, j, a) in ym["friction_angles"] if i == k and j == k]
                mat_ids.append(O.materials.append(CohFrictMat(
                    young=m["young"], poisson=m["poisson"], density=m["density"],
                    frictionAngle=own[0] if own else 0.0, isCohesive=True, normalCohesion=1e30,
                    shearCohesion=1e30, momentRotationLaw=True, fragile=False, label=str(m["name"]))))
            else:
                mat_ids.append(O.materials.append(FrictMat(
                    young=m["young"], poisson=m["poisson"], density=m["density"],
                    frictionAngle=0.0, label=str(m["name"]))))
        matches = [(mat_ids[i], mat_ids[j], ang) for (i, j, ang) in ym["friction_angles"]]
        names = [m["name"] for m in st["materials"]]
        sphere_mat = {}
        for k, yi in enumerate(ym["sphere_material"]):
            if yi is not None:
                sphere_mat[names[k]] = mat_ids[yi]

        spheres = st["spheres"]
        clumps = {c["id"]: c for c in st["clumps"]}
        done_clumps = set()
        for s in spheres:
            if s["clump"] < 0:
                b = utils.sphere(Vector3(s["x"], s["y"], s["z"]), s["r"], material=sphere_mat[s["material"]])
                yid = O.bodies.append(b)
                b.state.mass = s["mass"]
                b.state.inertia = Vector3(s["inertia"], s["inertia"], s["inertia"])
                b.state.vel = Vector3(s["vx"], s["vy"], s["vz"])
                b.state.angVel = Vector3(s["wx"], s["wy"], s["wz"])
                b.state.blockedDOFs = str(s["blocked"])
                self.sphere_id[s["id"]] = yid
                self.body_id[s["body"]] = yid
                self.body_of[yid] = s["body"]
                self.radius[yid] = s["r"]
                self.material[yid] = s["material"]
            elif s["clump"] not in done_clumps:
                c = clumps[s["clump"]]
                done_clumps.add(c["id"])
                self.add_clump(c, spheres, sphere_mat)
        self.wall_facets = {}  # our wall index -> YADE ids of its facets (one for a plane)
        self.facet_normal = {}  # YADE facet id -> unit normal from its vertices
        for f in ym["facets"]:
            w = st["walls"][f["wall"]]
            vs = [v3(p) for p in f["vertices"]]
            fb = utils.facet(vs, material=mat_ids[f["material"]], fixed=True)
            fid = O.bodies.append(fb)
            fb.state.vel = v3(f["velocity"])
            self.wall_id.setdefault(w["id"], fid)
            self.wall_facets.setdefault(w["id"], []).append(fid)
            self.wall_name[fid] = w["name"]
            self.facet_normal[fid] = (vs[1] - vs[0]).cross(vs[2] - vs[0]).normalized()
        self.rings = [r["wall"] for r in ym.get("rings", [])]
        self.facet_stats = {}
        self.servo = None
        if st.get("servo") is not None:
            self.servo = PlateServo(st["servo"], self.wall_id[st["servo"]["wall"]])
        self.pos0 = {b: Vector3(O.bodies[y].state.pos) for b, y in self.body_id.items()}
        self.facet_pos0 = {f: Vector3(O.bodies[f].state.pos) for f in self.wall_name}
        self.q0 = {b: Quaternion(O.bodies[y].state.ori) for b, y in self.body_id.items()}

        O.dt = st["dt"]
        if self.rolling is not None:
            # Rolling resistance: the moment law of CohFrictPhys on non-cohesive contacts. Its
            # normal and shear law is the plain frictional one (Fn = kn·un, incremental shear
            # spring rotated with the contact, |Fs| <= tan(phi)·Fn, the contact erased in tension),
            # kn and ks from the same moduli formula as FrictPhys, the friction angle the smaller
            # of the two materials' (checked against every pair in own_friction_angles).
            loop = InteractionLoop(
                [Ig2_Sphere_Sphere_ScGeom6D(avoidGranularRatcheting=False), Ig2_Facet_Sphere_ScGeom6D()],
                [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(label="ip2roll")],
                [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True, always_use_moment_law=True,
                                                           label="law2roll")],
            )
        elif self.bonded:
            loop = InteractionLoop(
                [Ig2_Sphere_Sphere_ScGeom6D(avoidGranularRatcheting=False), Ig2_Facet_Sphere_ScGeom6D()],
                [Ip2_CohFrictMat_CohFrictMat_CohFrictPhys(setCohesionNow=True, label="ip2coh")],
                [Law2_ScGeom6D_CohFrictPhys_CohesionMoment(useIncrementalForm=True, label="law2coh")],
            )
        else:
            loop = InteractionLoop(
                [Ig2_Sphere_Sphere_ScGeom(avoidGranularRatcheting=False), Ig2_Facet_Sphere_ScGeom()],
                [Ip2_FrictMat_FrictMat_FrictPhys(frictAngle=MatchMaker(matches=matches))],
                [Law2_ScGeom_FrictPhys_CundallStrack()],
            )
        O.engines = [
            ForceResetter(),
            InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Facet_Aabb()]),
            loop,
            PyRunner(command="_sandrubber_step()", iterPeriod=1, initRun=True),
            NewtonIntegrator(damping=st["damping"], gravity=v3(st["gravity"]), label="newton"),
        ]
        self.bond_pairs = set()
        if self.bonded:
            self.make_bonds()
        for ld in st.get("loads", []):
            yid = self.body_id[ld["body"]]
            O.forces.setPermF(yid, v3(ld["force"]))
            O.forces.setPermT(yid, v3(ld["moment"]))

    def own_friction_angles(self, ym):
        """One friction angle per material such that min(own_i, own_j) is every pair's angle
        (Ip2_CohFrictMat takes the smaller of the two materials' angles); refuses otherwise."""
        n = len(ym["materials"])
        own = [None] * n
        for (i, j, a) in ym["friction_angles"]:
            if i == j:
                own[i] = a
        for k in range(n):
            if own[k] is None:
                pairs = [a for (i, j, a) in ym["friction_angles"] if k in (i, j)]
                own[k] = min(pairs) if pairs else 0.0
        for (i, j, a) in ym["friction_angles"]:
            if abs(min(own[i], own[j]) - a) > 1e-15 * max(a, 1.0):
                fail("friction angle %g of materials %s-%s is not the smaller of the two materials' own "
                     "angles (%g, %g): CohFrictMat cannot express it" % (a, ym["materials"][i]["name"],
                                                                      ym["materials"][j]["name"], own[i], own[j]))
        return own

    def rolling_material(self, m, angle):
        """CohFrictMat of a mapped material with the moment law on and no cohesion. Material-level
        rolling parameters are the equal-radius mapping (alphaKr = 1/4: kr = R1·R2·ks/4 = ks·Rbar^2
        for R1 = R2; etaRoll = mu_r/2: min(etaRoll·R) = mu_r·Rbar for R1 = R2); they act only until
        fix_rolling sets each contact's exact kr and limit (at most `fix_every` steps). Facets get
        no rolling parameters of their own (alphaKr = 0 gives kr = 0 at birth), fixed the same way."""
        rl = self.rolling
        sphere = not str(m["name"]).startswith("wall:")
        return CohFrictMat(
            young=m["young"], poisson=m["poisson"], density=m["density"], frictionAngle=angle,
            isCohesive=False, momentRotationLaw=True, fragile=True,
            alphaKr=0.25 if sphere else 0.0, alphaKtw=0.0,
            etaRoll=0.5 * rl["mu_r"] if sphere else 1e3, etaTwist=-1.0, label=str(m["name"]))

    def rolling_radius(self, i):
        """Rbar of interaction `i` when rolling resistance acts on it (our rrlinear: r1·r2/(r1 + r2)
        between spheres, r against a wall), else None."""
        mats = self.rolling["materials"]
        ra, rb = self.radius.get(i.id1), self.radius.get(i.id2)
        if ra is not None and rb is not None:
            if self.material[i.id1] in mats or self.material[i.id2] in mats:
                return ra * rb / (ra + rb)
            return None
        sph = i.id1 if ra is not None else i.id2
        if self.material.get(sph) in mats:
            return self.radius[sph]
        return None

    def fix_rolling(self):
        """Sets our exact rrlinear constants on every contact Ip2 made since the last call:
        kr = ks·Rbar^2 (ks as YADE gave it, equal to ours) and the moment limit mu_r·Rbar·|Fn|
        (maxRollPl = mu_r·Rbar); a contact without rolling gets kr = 0 and limit 0. Records the
        ratios of the material-level values to these (sphere pairs): the mapping error a run with
        only material-level alphaKr and etaRoll would have, (R1 + R2)^2/(4·R1·R2) >= 1 for kr and
        min(R1, R2)·(R1 + R2)/(2·R1·R2) <= 1 for the limit."""
        mu_r = self.rolling["mu_r"]
        stt = self.rolling_stats
        if stt is None:
            stt = self.rolling_stats = {"fixed_contacts": 0, "sphere_kr_ratio": [1e300, -1e300, 0.0],
                                        "sphere_limit_ratio": [1e300, -1e300, 0.0], "sphere_contacts": 0,
                                        "wall_contacts": 0, "passes": 0, "checks": []}
        stt["passes"] += 1
        t0 = time.time()
        done, now = self.rolling_done, set()
        for i in O.interactions:
            if not i.isReal:
                continue
            # An interaction is new when its (ids, step made real) was not seen by the last pass.
            key = (i.id1, i.id2, i.iterMadeReal)
            now.add(key)
            if key in done:
                continue
            rbar = self.rolling_radius(i)
            ph = i.phys
            kr, lim = (ph.ks * rbar * rbar, mu_r * rbar) if rbar is not None else (0.0, 0.0)
            if rbar is not None and i.id1 in self.radius and i.id2 in self.radius:
                if kr > 0.0 and lim > 0.0:
                    for key, r in (("sphere_kr_ratio", ph.kr / kr), ("sphere_limit_ratio", ph.maxRollPl / lim)):
                        a = stt[key]
                        a[0], a[1], a[2] = min(a[0], r), max(a[1], r), a[2] + r
                stt["sphere_contacts"] += 1
            elif rbar is not None:
                stt["wall_contacts"] += 1
            ph.kr = kr
            ph.maxRollPl = lim
            stt["fixed_contacts"] += 1
            if len(stt["checks"]) < 20:
                stt["checks"].append({"ids": [i.id1, i.id2], "rbar": rbar, "ks": ph.ks, "kr": ph.kr,
                                      "maxRollPl": ph.maxRollPl, "iter": O.iter})
        self.rolling_done = now
        stt["seconds"] = stt.get("seconds", 0.0) + time.time() - t0

    def make_bonds(self):
        """Creates the bond interactions before the first step (utils.createInteraction runs Ig2 and
        Ip2 at the initial positions), sets our kn, ks, kr, ktw and the reference penetration
        `unp` (so a bond at rest carries no force, as ours), then stops Ip2 making later contacts
        cohesive. Only the bond acts between neighbours: linear_part must be "none"."""
        for b in self.st["bonds"]:
            if b["linear_part"] != "none":
                fail("bond %d: linear_part %r has no YADE mapping here (only \"none\")" % (b["id"], b["linear_part"]))
            a, c = self.sphere_id[b["spheres"][0]], self.sphere_id[b["spheres"][1]]
            i = utils.createInteraction(a, c)
            ph = i.phys
            ph.kn, ph.ks, ph.kr, ph.ktw = b["kn"], b["ks"], b["kr"], b["ktw"]
            ph.unp = i.geom.penetrationDepth
            ph.cohesionBroken = False
            ph.momentRotationLaw = True
            self.bond_pairs.add((min(a, c), max(a, c)))
        ip2coh.setCohesionNow = False
        print("sandrubber_yade: %d bonds made (kn %.17g, ks %.17g, kr %.17g, ktw %.17g)"
              % (len(self.bond_pairs), b["kn"], b["ks"], b["kr"], b["ktw"]))

    def check_bonds(self):
        """Every interaction that is not a bond must not be cohesive (spheres k, k+2 of a fibre
        touch at rest): counted, and made cohesionless if Ip2 made it cohesive."""
        n = 0
        for i in O.interactions:
            if not i.isReal or (min(i.id1, i.id2), max(i.id1, i.id2)) in self.bond_pairs:
                continue
            if not i.phys.cohesionBroken:
                i.phys.cohesionBroken = True
                i.phys.normalAdhesion = 0.0
                i.phys.shearAdhesion = 0.0
                n += 1
        return n
        if st["rotation_scheme"] != "yade" and st["clumps"]:
            print("sandrubber_yade: note: our run uses rotation_scheme = %r; YADE's aspherical "
                  "integrator is the 'yade' scheme" % st["rotation_scheme"])

    def add_clump(self, c, spheres, sphere_mat):
        members = [spheres[i] for i in c["members"]]
        bodies = [utils.sphere(Vector3(s["x"], s["y"], s["z"]), s["r"], material=sphere_mat[s["material"]])
                  for s in members]
        ghosts = steering_ghosts(c, members)
        bodies += [utils.sphere(p, r, material=sphere_mat[members[0]["material"]]) for (p, r) in ghosts]
        cid, ids = O.bodies.appendClumped(bodies, discretization=0)
        # The ghosts have done their work in Clump::updateProperties; erasing a member does not
        # recompute the clump (checked below: centre and axes stay ours), so they cost nothing later.
        for g in ids[len(members):]:
            O.bodies.erase(g)
        ids = ids[:len(members)]
        cb = O.bodies[cid]
        # YADE's clump frame is the principal frame of its sum-of-members inertia (ghosts included).
        # Our exact (union) mass and inertia are imposed on it; that is only consistent if YADE's
        # centre and principal axes are ours (by symmetry, or steered by the ghosts), checked here.
        cy = cb.state.pos
        cc = v3(c["centre"])
        size = max(s["r"] for s in members)
        if (cy - cc).norm() > 1e-12 * size:
            fail("clump %d: YADE's centre %s differs from ours %s by %g m: cannot impose our mass properties"
                 % (c["id"], cy, cc, (cy - cc).norm()))
        # Our inertia tensor (global axes) seen in YADE's body frame: I_b = R^T I_g R.
        rot = cb.state.ori.toRotationMatrix()
        ig = Matrix3(*[x for row in c["inertia_tensor"] for x in row])
        ib = rot.transpose() * ig * rot
        off = max(abs(ib[i, j]) for i in range(3) for j in range(3) if i != j)
        if off > 1e-10 * (ib[0, 0] + ib[1, 1] + ib[2, 2]):
            fail("clump %d: our inertia tensor is not diagonal in YADE's clump frame (off-diagonal "
                 "%g): principal axes differ" % (c["id"], off))
        cb.state.mass = c["mass"]
        cb.state.inertia = Vector3(ib[0, 0], ib[1, 1], ib[2, 2])
        # updateProperties zeroes the velocities: set them after appendClumped. The aspherical
        # integrator advances the angular momentum, which is not derived from angVel: set it too.
        cb.state.vel = v3(c["velocity"])
        cb.state.angVel = v3(c["omega"])
        cb.state.angMom = v3(c["angular_momentum"])
        cb.state.blockedDOFs = str(c["blocked"])
        self.body_id[c["body"]] = cid
        self.members[cid] = list(ids)
        for s, yid in zip(members, ids):
            self.sphere_id[s["id"]] = yid
            self.body_of[yid] = c["body"]
            self.radius[yid] = s["r"]
            self.material[yid] = s["material"]
        self.ghosts += len(ghosts)
        if self.clump_notes < 5:
            self.clump_notes += 1
            print("sandrubber_yade: clump %d: YADE sum-of-members mass would be %.17g, ours (imposed) %.17g; "
                  "principal moments imposed %s; %d steering ghosts, centre %.3g m, off-diagonal %.3g of the trace"
                  % (c["id"], sum(O.bodies[i].state.mass for i in ids), c["mass"], cb.state.inertia,
                     len(ghosts), (cy - cc).norm(), off / (ib[0, 0] + ib[1, 1] + ib[2, 2])))

    # --- probes ------------------------------------------------------------------------------
    def wall_force(self, w):
        """Force of the spheres on our wall `w`: the sum over its facets."""
        f = Vector3(0, 0, 0)
        for fid in self.wall_facets[w]:
            f = f + O.forces.f(fid, sync=True)
        return f

    def outside_extent(self, w, x):
        """True when a sphere centred at `x` is outside the extent in which our wall `w` acts
        (src/engine/wall.rs: a cylinder between its end planes, a ring face in front of it and
        between its radii), at the wall's present displacement."""
        sh = self.st["walls"][w]["shape"]
        fid = self.wall_id[w]
        disp = O.bodies[fid].state.pos - self.facet_pos0[fid]
        if sh["kind"] == "cylinder":
            h = (x - v3(sh["base"]) - disp).dot(v3(sh["axis"]))
            return h < 0.0 or h > sh["height"]
        if sh["kind"] == "annulus":
            n = v3(sh["normal"])
            q = x - v3(sh["centre"]) - disp
            d = q.dot(n)
            rd = (q - n * d).norm()
            return d < 0.0 or rd < sh["inner"] or rd > sh["outer"]
        return False

    def count_facet_contacts(self):
        """Per faceted ring: touching sphere-facet contacts, those through a facet edge or corner
        (contact normal not the facet's), and the spheres touching two or more facets of the same
        ring (module docs of src/harness/yade_map.rs). Accumulated over every 20th recorded step."""
        for w in self.rings:
            per_sphere = {}
            edge = 0
            edge_f = Vector3(0, 0, 0)
            out = 0
            out_f = Vector3(0, 0, 0)
            n = 0
            for fid in self.wall_facets.get(w, []):
                for i in O.bodies[fid].intrs():
                    if not i.isReal or i.geom.penetrationDepth <= 0:
                        continue
                    n += 1
                    sph = i.id2 if i.id1 == fid else i.id1
                    per_sphere[sph] = per_sphere.get(sph, 0) + 1
                    if self.outside_extent(w, O.bodies[sph].state.pos):
                        out += 1
                        f = i.phys.normalForce + i.phys.shearForce
                        out_f = out_f + (-f if i.id1 == fid else f)
                    if abs(i.geom.normal.dot(self.facet_normal[fid])) < 1.0 - 1e-9:
                        edge += 1
                        # Force of the sphere on the facet (Law2 puts -F on id1, +F on id2).
                        f = i.phys.normalForce + i.phys.shearForce
                        edge_f = edge_f + (-f if i.id1 == fid else f)
            name = self.st["walls"][w]["name"]
            acc = self.facet_stats.setdefault(name, {"samples": 0, "contacts": 0, "edge_or_corner": 0, "spheres": 0,
                                                     "spheres_on_two_or_more_facets": 0,
                                                     "edge_or_corner_force_sum_N": [0.0, 0.0, 0.0],
                                                     "centre_outside_extent": 0,
                                                     "centre_outside_extent_force_sum_N": [0.0, 0.0, 0.0]})
            acc["samples"] += 1
            acc["centre_outside_extent"] += out
            for c in range(3):
                acc["edge_or_corner_force_sum_N"][c] += edge_f[c]
                acc["centre_outside_extent_force_sum_N"][c] += out_f[c]
            acc["contacts"] += n
            acc["edge_or_corner"] += edge
            acc["spheres"] += len(per_sphere)
            acc["spheres_on_two_or_more_facets"] += sum(1 for c in per_sphere.values() if c > 1)

    def probe(self, p):
        k = p["kind"]
        ax = {"x": 0, "y": 1, "z": 2}
        if k == "contact_fn":
            a, b = self.sphere_id[p["a"]], self.sphere_id[p["b"]]
            try:
                i = O.interactions[a, b]
            except IndexError:
                return 0.0
            if not i.isReal:
                return 0.0
            return i.phys.normalForce.norm()
        if k == "contact_overlap":
            a, b = self.sphere_id[p["a"]], self.sphere_id[p["b"]]
            d = (O.bodies[b].state.pos - O.bodies[a].state.pos).norm()
            return self.radius[a] + self.radius[b] - d
        if k == "wall_force":
            return self.wall_force(p["wall"])[ax[p["axis"]]]
        if k == "wall_load":
            weight = sum(O.bodies[y].state.mass for y in self.body_id.values()) * v3(self.st["gravity"]).norm()
            return self.wall_force(p["wall"])[ax[p["axis"]]] / weight
        if k == "wall_stress":
            return sum(self.wall_force(w)[ax[p["axis"]]] for w in p["walls"]) / p["area"]
        if k == "wall_disp":
            fid = self.wall_id[p["wall"]]
            return (O.bodies[fid].state.pos - self.facet_pos0[fid])[ax[p["axis"]]]
        if k in ("disp", "vel", "omega", "rot"):
            st = O.bodies[self.body_id[p["body"]]].state
            if k == "disp":
                return (st.pos - self.pos0[p["body"]])[ax[p["axis"]]]
            if k == "vel":
                return st.vel[ax[p["axis"]]]
            if k == "omega":
                return st.angVel[ax[p["axis"]]]
            q = st.ori * self.q0[p["body"]].conjugate()
            w = quat_wxyz(q)
            if w[0] < 0:
                w = tuple(-x for x in w)
            return w["wxyz".index(p["comp"])]
        if k in ("vel_sync", "omega_sync"):
            return self.sync(p)
        if k == "body_force":
            # A clump's contact forces act on its members and are summed into the clump by
            # NewtonIntegrator (after this probe): add them here, as our body force is.
            yid = self.body_id[p["body"]]
            f = O.forces.f(yid, sync=True)
            for m in self.members.get(yid, []):
                f = f + O.forces.f(m, sync=True)
            return f[ax[p["axis"]]]
        if k == "body_torque":
            # About the body's centre; a clump's members add their moments and the moments of their
            # forces about the clump centre (as NewtonIntegrator will).
            yid = self.body_id[p["body"]]
            t = O.forces.t(yid, sync=True)
            c = O.bodies[yid].state.pos
            for m in self.members.get(yid, []):
                t = t + O.forces.t(m, sync=True) + (O.bodies[m].state.pos - c).cross(O.forces.f(m, sync=True))
            return t[ax[p["axis"]]]
        if k in ("contacts", "coordination"):
            if self.pair_count[0] != O.iter:  # one pass over the interactions per recorded step
                n = 0
                pairs = set()
                for i in O.interactions:
                    if not i.isReal or i.id1 not in self.body_of or i.id2 not in self.body_of:
                        continue
                    ba, bb = self.body_of[i.id1], self.body_of[i.id2]
                    if ba == bb or i.geom.penetrationDepth <= 0:
                        continue
                    n += 1
                    pairs.add((min(ba, bb), max(ba, bb)))
                self.pair_count = (O.iter, n, pairs)
            _, n, pairs = self.pair_count
            if k == "contacts":
                return float(n)
            return 2.0 * len(pairs) / len(self.body_id)
        if k == "solid_fraction":
            lo, hi = p["lo"], p["hi"]
            vol = 0.0
            for yid, r in self.radius.items():
                x = O.bodies[yid].state.pos
                if lo[0] <= x[0] <= hi[0] and lo[1] <= x[1] <= hi[1]:
                    vol += ball_slab_volume(x[2], r, lo[2], hi[2])
            return vol / ((hi[0] - lo[0]) * (hi[1] - lo[1]) * (hi[2] - lo[2]))
        if k == "union_fraction":
            return self.union_fraction(p["lo"], p["hi"], p["n"])
        raise ValueError("probe kind %r is not implemented for YADE" % k)

    def union_fraction(self, lo, hi, n):
        """Fraction of the lattice points lo + (i + 1/2) h, h = (hi - lo)/n, strictly inside at least
        one sphere (src/harness/probe.rs union_fraction, same points, same arithmetic)."""
        import numpy as np
        h = [(hi[k] - lo[k]) / n[k] for k in range(3)]
        inside = np.zeros((n[0], n[1], n[2]), dtype=bool)
        for yid, r in self.radius.items():
            c = O.bodies[yid].state.pos
            rng = [None, None, None]
            for k in (2, 0, 1):  # z first: most spheres are above or below the slab
                a = max(math.ceil((c[k] - r - lo[k]) / h[k] - 0.5) - 1, 0)
                b = min(math.floor((c[k] + r - lo[k]) / h[k] - 0.5) + 1, n[k] - 1)
                if b < a:
                    break
                rng[k] = (a, b)
            if rng[1] is None:
                continue
            d = [lo[k] + (np.arange(rng[k][0], rng[k][1] + 1) + 0.5) * h[k] - c[k] for k in range(3)]
            d2 = (d[0] * d[0])[:, None, None] + (d[1] * d[1])[None, :, None] + (d[2] * d[2])[None, None, :]
            inside[rng[0][0]:rng[0][1] + 1, rng[1][0]:rng[1][1] + 1, rng[2][0]:rng[2][1] + 1] |= d2 < r * r
        return float(inside.sum()) / inside.size

    def sync(self, p):
        """v(n) = v(n-1/2) + dt/2 a(n), with a(n) damped as NewtonIntegrator.cundallDamp2nd does
        (a_i *= 1 - d sign(a_i (v_i + dt/2 a_i))), gravity included; NaN for clumps."""
        yid = self.body_id[p["body"]]
        b = O.bodies[yid]
        if b.isClump:
            return float("nan")
        i = {"x": 0, "y": 1, "z": 2}[p["axis"]]
        st, dt, d = b.state, O.dt, self.st["damping"]
        if p["kind"] == "vel_sync":
            v = st.vel[i]
            a = O.forces.f(yid, sync=True)[i] / st.mass + self.st["gravity"][i]
        else:
            v = st.angVel[i]
            a = O.forces.t(yid, sync=True)[i] / st.inertia[i]
        a *= 1.0 - d * sign(a * (v + 0.5 * dt * a))
        return v + 0.5 * dt * a

    def step(self):
        st = self.st
        n = O.iter
        last = st["steps"] - 1
        if self.bonded:
            made = self.check_bonds()
            if made:
                print("sandrubber_yade: step %d: %d non-bond interactions made cohesionless" % (n, made))
        if self.rolling is not None and n % self.rolling["fix_every"] == 0:
            self.fix_rolling()
        if self.servo is not None:
            self.servo.apply()
        if n % st["record_every"] == 0 or n == last:
            if self.rings and len(self.rows) % 20 == 0:
                self.count_facet_contacts()
            self.rows.append([n, O.time] + [self.probe(c["probe"]) for c in self.probes])
            if len(self.seen) < 50:
                self.check_stiffness()
        ve = st["vtk_every"]
        if n == 0 or n == last or (ve > 0 and n % ve == 0):
            self.frame()

    # --- checks ------------------------------------------------------------------------------
    def check_stiffness(self):
        """kn, ks, tan(phi) YADE gave each new contact (up to 50), against our law at its radii."""
        seen = self.seen
        for i in O.interactions:
            if len(seen) >= 50:
                break
            if not i.isReal or (i.id1, i.id2) in self.checked:
                continue
            if (min(i.id1, i.id2), max(i.id1, i.id2)) in self.bond_pairs:
                continue
            self.checked.add((i.id1, i.id2))
            ra, rb = self.radius.get(i.id1), self.radius.get(i.id2)
            if ra is not None and rb is not None:
                mats = sorted([self.material[i.id1], self.material[i.id2]])
                pair = [p for p in self.st["pairs"] if p["contact"] == "sphere-sphere" and sorted(p["materials"]) == mats]
                r1, r2 = ra, rb
            else:
                sph, fac = (i.id1, i.id2) if ra is not None else (i.id2, i.id1)
                wall = self.wall_name.get(fac)
                pair = [p for p in self.st["pairs"] if p["contact"] == "sphere-wall" and p["wall"] == wall
                        and p["materials"][0] == self.material.get(sph)]
                r1, r2 = self.radius[sph], None
            if not pair:
                continue
            kn, ks, mu = our_law(pair[0], r1, r2)
            ph = i.phys
            d = max(abs(ph.kn - kn) / kn, abs(ph.ks - ks) / ks,
                    abs(ph.tangensOfFrictionAngle - mu) / mu if mu > 0 else abs(ph.tangensOfFrictionAngle))
            self.worst = max(self.worst, d)
            seen.append({"contact": pair[0]["contact"], "radii": [r1, r2], "yade": [ph.kn, ph.ks, ph.tangensOfFrictionAngle],
                         "ours": [kn, ks, mu], "rel_mismatch": d})
        self.checks = {"compared_contacts": len(seen), "max_rel_mismatch": self.worst, "contacts": seen}

    # --- output ------------------------------------------------------------------------------
    def frame(self, vtkdir="vtk"):
        if not os.path.isdir(vtkdir):
            os.makedirs(vtkdir)
        k = len(self.frames)
        name = "spheres_%06d.vtu" % k
        ids = sorted(self.radius)
        pts, rad, bid, vel, ang, frc = [], [], [], [], [], []
        for yid in ids:
            s = O.bodies[yid].state
            pts.append(s.pos)
            rad.append(self.radius[yid])
            bid.append(self.body_of[yid])
            vel.append(s.vel)
            ang.append(s.angVel)
            frc.append(O.forces.f(yid, sync=True))
        n = len(ids)

        def vec(rows):
            return "\n".join("%.17g %.17g %.17g" % (r[0], r[1], r[2]) for r in rows)

        with open(os.path.join(vtkdir, name), "w") as f:
            f.write('<?xml version="1.0"?>\n<VTKFile type="UnstructuredGrid" version="0.1" byte_order="LittleEndian">\n'
                    '<UnstructuredGrid>\n<Piece NumberOfPoints="%d" NumberOfCells="%d">\n' % (n, n))
            f.write('<Points>\n<DataArray type="Float64" NumberOfComponents="3" format="ascii">\n%s\n</DataArray>\n</Points>\n' % vec(pts))
            f.write('<Cells>\n<DataArray type="Int64" Name="connectivity" format="ascii">\n%s\n</DataArray>\n'
                    % " ".join(str(i) for i in range(n)))
            f.write('<DataArray type="Int64" Name="offsets" format="ascii">\n%s\n</DataArray>\n'
                    % " ".join(str(i + 1) for i in range(n)))
            f.write('<DataArray type="UInt8" Name="types" format="ascii">\n%s\n</DataArray>\n</Cells>\n'
                    % " ".join("1" for _ in range(n)))
            f.write('<PointData Scalars="radius">\n')
            f.write('<DataArray type="Float64" Name="radius" format="ascii">\n%s\n</DataArray>\n'
                    % " ".join("%.17g" % r for r in rad))
            f.write('<DataArray type="Int64" Name="id" format="ascii">\n%s\n</DataArray>\n'
                    % " ".join(str(b) for b in bid))
            for nm, rows in (("v", vel), ("w", ang), ("force", frc)):
                f.write('<DataArray type="Float64" Name="%s" NumberOfComponents="3" format="ascii">\n%s\n</DataArray>\n'
                        % (nm, vec(rows)))
            f.write('</PointData>\n</Piece>\n</UnstructuredGrid>\n</VTKFile>\n')
        self.frames.append((O.time, "vtk/" + name))

    def write(self, csv_path="yade_history.csv", pvd_path="series.pvd"):
        cols = ["step", "time_s"] + [c["name"] for c in self.probes]
        with open(csv_path, "w") as f:
            f.write(",".join(cols) + "\n")
            for r in self.rows:
                f.write("%d,%s\n" % (r[0], ",".join("%.17g" % x for x in r[1:])))
        with open(pvd_path, "w") as f:
            f.write('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n<Collection>\n')
            for t, name in self.frames:
                f.write('<DataSet timestep="%.17g" group="" part="0" name="spheres" file="%s"/>\n' % (t, name))
            f.write('</Collection>\n</VTKFile>\n')
        checks = dict(getattr(self, "checks", {}))
        if self.facet_stats:
            checks["facet_contacts"] = self.facet_stats
        if self.rolling_stats is not None:
            r = dict(self.rolling_stats)
            for key in ("sphere_kr_ratio", "sphere_limit_ratio"):
                a = r[key]
                r[key] = {"min": a[0], "max": a[1], "mean": a[2] / max(r["sphere_contacts"], 1)}
            checks["rolling"] = dict(r, mu_r=self.rolling["mu_r"], fix_every=self.rolling["fix_every"])
        with open("yade_checks.json", "w") as f:
            json.dump(checks, f, indent=1)


def main(expect_case, rolling=None):
    """Runs the state.json named on the command line (default ./state.json) for case `expect_case`;
    `rolling` (dict: mu_r, materials, fix_every) switches rolling resistance on (Case.build)."""
    path = sys.argv[1] if len(sys.argv) > 1 else "state.json"
    st = load_state(path)
    if st["case"] != expect_case:
        fail("%s is for case %r, this script is for %r" % (path, st["case"], expect_case))
    case = Case(st, rolling)
    if rolling is not None:
        print("sandrubber_yade: rolling resistance mu_r = %.17g on contacts of %s (kr = ks*Rbar^2, "
              "|M| <= mu_r*Rbar*|Fn|, set on each new contact within %d steps)"
              % (rolling["mu_r"], ", ".join(rolling["materials"]), rolling["fix_every"]))
    import __main__
    __main__._sandrubber_step = case.step
    print("sandrubber_yade: case %s, %d spheres, %d clumps, %d facets, dt = %.17g s, %d steps"
          % (st["case"], len(case.radius), len(st["clumps"]), len(case.wall_id), O.dt, st["steps"]))
    O.run(st["steps"], True)
    case.write()
    for name, acc in sorted(case.facet_stats.items()):
        m = max(acc["samples"], 1)
        print("sandrubber_yade: facet contacts of ring %s (summed over every 20th recorded step): %d contacts, %d through "
              "an edge or corner, %d of %d spheres on two or more facets, %d with the sphere centre outside the "
              "extent of our wall; mean force per sampled step of the edge and corner contacts (%.4g, %.4g, %.4g) N, "
              "of the contacts outside our extent (%.4g, %.4g, %.4g) N"
              % (name, acc["contacts"], acc["edge_or_corner"], acc["spheres_on_two_or_more_facets"], acc["spheres"],
                 acc["centre_outside_extent"],
                 acc["edge_or_corner_force_sum_N"][0] / m, acc["edge_or_corner_force_sum_N"][1] / m,
                 acc["edge_or_corner_force_sum_N"][2] / m,
                 acc["centre_outside_extent_force_sum_N"][0] / m, acc["centre_outside_extent_force_sum_N"][1] / m,
                 acc["centre_outside_extent_force_sum_N"][2] / m))
    if case.rolling_stats is not None:
        r = case.rolling_stats
        m = max(r["sphere_contacts"], 1)
        print("sandrubber_yade: rolling: %d contacts given our kr and limit (%d sphere pairs, %d sphere-wall); "
              "material-level values over ours on the sphere pairs: kr %.4f-%.4f (mean %.4f), limit %.4f-%.4f "
              "(mean %.4f); %.1f s in %d passes" % (r["fixed_contacts"], r["sphere_contacts"], r["wall_contacts"],
                               r["sphere_kr_ratio"][0], r["sphere_kr_ratio"][1], r["sphere_kr_ratio"][2] / m,
                               r["sphere_limit_ratio"][0], r["sphere_limit_ratio"][1],
                               r["sphere_limit_ratio"][2] / m, r.get("seconds", 0.0), r["passes"]))
    chk = getattr(case, "checks", {})
    print("sandrubber_yade: wrote yade_history.csv (%d rows), series.pvd (%d frames); stiffness check: "
          "%d contacts, max relative mismatch %.3g" % (len(case.rows), len(case.frames),
                                                       chk.get("compared_contacts", 0), chk.get("max_rel_mismatch", 0.0)))
