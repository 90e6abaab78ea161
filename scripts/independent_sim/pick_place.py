#!/usr/bin/python3
"""Independent simulated teleoperator for scenario A ("pick_place"), HDF5 schema v1.

Written from BRIEF.md sections 2-3 and thesis chapter 3 only (no look at the other team's
simulator).  Run with /usr/bin/python3 (needs numpy + h5py):

    scripts/independent_sim/pick_place.py --out FILE.h5 --episodes N --seed S --style brief|elderly|jittery|
                      hesitant|expert|laggy|mixed

Every episode draws from its own streams, SeedSequence([seed, episode]) (spawned into scene,
motor and sensor streams); per-operator quantities come from SeedSequence([seed, 1_000_000 +
operator]).  Output is deterministic for a seed (HDF5 object time tracking is off, so the
file is byte-identical too).  The file is written to FILE.h5.tmp-<pid> and renamed at the end.

DESIGN CHOICES (everything the BRIEF leaves open), with reasons
----------------------------------------------------------------
Frames and mapping
* World frame: z up, table z = 0, x to the operator's right, y away from the operator (the
  operator looks at the RViz scene from behind the gripper's start).  Sensor frame is Leap's:
  x right, y up, z toward the operator.  Sensor-to-world for velocity: world (vx, vy) =
  GAIN * (sx, -sz); sensor height (y) is ignored because the gripper lives on a plane.
  Reason: the natural "push forward = robot moves away" mapping of a desk-mounted Leap.
* GAIN = 2.0.  Reaches on the table are 0.4-0.6 m; Leap's comfortable interaction box is
  ~ +-120 mm deep at 200 mm height, so a 2x gain keeps hand travel within ~0.3 m.
* Hand neutral position (0, 200 mm, 0) in the sensor frame (Leap's recommended height);
  per-episode start offset U(+-80 mm) in x and z, height U(150, 300) mm (BRIEF).
* The operator's hand command maps to gripper motion as velocity control: the operator
  plans a gripper path (what they see), and moves the hand with gripper_velocity / GAIN.
  The gripper integrates the MEASURED hand velocity: e[k] = e[k-1] + GAIN*M*v_meas[k]*dt_k,
  so integrating the stored hand/velocity reproduces effector/position exactly.
* Measured velocity = Leap-like smoothed derivative of the measured position, an EMA with
  alpha = 0.5 of (p_meas[k]-p_meas[k-1])/dt_k; on re-acquisition after a dropout the
  estimate restarts from the true velocity + N(0, 20 mm/s) (Leap re-initialises its
  filter, so the jump in position across the gap is NOT integrated: the gripper keeps a
  residual offset that the operator must correct visually, as on a real robot).
* During a dropout every hand/* row repeats the last tracked row (BRIEF), including the
  velocity, so the gripper keeps moving with the held command (a robot that receives
  no new frame keeps its last velocity set-point).
* Gripper yaw: effector/yaw = -(palm_yaw_meas - palm_yaw_meas[0]) wrapped to (-pi, pi]
  (Leap yaw is positive to the right = clockwise seen from above = negative about world z;
  the robot starts at yaw 0).  True palm yaw = per-episode offset N(0, 10 deg) + a low-pass
  (tau 0.3 s) of kappa * heading of the hand's motion (forearm aligns with the reach;
  kappa ~ U(0.2, 0.6) per operator; backward motion folded to +-90 deg) weighted by
  speed^2/(speed^2 + (3 cm/s)^2), + an OU wander (2 deg, tau 1 s).  Pitch and roll: episode
  offsets N(0, 8 deg) + OU wander (3 deg).  hand/palm_normal = R*(0,-1,0) (palm down),
  direction = R*(0,0,-1); both rotated by N(0, 2 deg) noise per axis (BRIEF); hand/yaw =
  atan2(d.x, -d.z) of the NOISY direction (Leap's definition).
* Hand height: start height + OU drift (sd 10 mm, tau 1.5 s): nobody holds a hand at a
  constant height, and it drives the height-dependent sensor noise sigma(h).
Scene (metres)
* K = 3 objects (thesis: "three objects' x, y"), aligned on a line whose centre is
  U(0.42, 0.55) ahead of the start and U(+-0.05) sideways, tilted U(+-15 deg) from world x;
  spacing U(0.18, 0.25), radius U(0.025, 0.035), height U(0.10, 0.16), z_base 0.
  Reason: a Baxter gripper opening is ~8 cm, so graspable cylinders of 5-7 cm diameter;
  three objects spread over ~0.4-0.5 m of a table in front of the robot, leaving room for
  the gripper between neighbours.  (Spacing was 0.13-0.18 in the first draft; widened
  during calibration, see CALIBRATION below.)
* scene/line: from the first object - 0.75*spacing to the last + 0.75*spacing along the
  line (BRIEF asks >= 0.5 spacing); objects are indexed in increasing u.
* Gripper plane height z_g = 0.5 * min(object height) ("fixed and predefined according to
  the placement of all objects": grasping every object at mid-height); start =
  (N(0,1 cm), N(0,1 cm), z_g).  Gripper radius 3.5 cm (footprint of a Baxter parallel
  gripper's open fingers around a 5-7 cm object, seen from above).
* Goal (green circle): side +-1 at random, (side*U(0.28, 0.38), U(0.05, 0.20), 0) -- on
  the table, beside and behind the object line, so the carry leg is a distinct motion.
  Goal radius 4 cm (used only for the corrective-submovement threshold).
* Obstacles: blue cylinders (posts), radius U(0.02, 0.035), height U(0.18, 0.25) (taller
  than the gripper plane, so they must be avoided).  A configuration is drawn per episode:
  no blocking obstacle (p 0.50), one on the start->target line (p 0.35; at a fraction
  U(0.50, 0.75) of the way -- the thesis's baseline "correctly predicts during the last
  40 % ... usually the gripper has passed the obstacle" --, lateral offset
  U(+-0.4)*(r_obs + r_gripper)), two on it (p 0.15; fractions U(0.28, 0.40) and
  U(0.62, 0.78), offsets of opposite sign).  In addition, with p 0.6, one distractor
  obstacle placed off the target's path (clear of it by >= 12 cm, so it does not sit in a
  detour corridor) between the start and the line, so an obstacle does not give the
  target away.  All obstacles keep >= 4 cm from objects, start and goal.
* Target uniform over the 3 objects.
Operator (BRIEF recipe, style "brief")
* A leg is a chain of general quintics start -> via ... -> end.  Knot times follow a
  minimum-jerk progress along the polyline: arc-length fraction f = mj(w), mj(w) =
  10w^3 - 15w^4 + 6w^5, w = (c/T)^0.8 (c = leg clock), so a leg without vias IS the
  brief's min-jerk with the tau^0.8 warp, and via knots get the speed that progress law
  has there, along the Catmull-Rom direction (next - previous), acceleration 0.  The first
  segment of a leg that starts at rest is a quintic in the warped phase; later segments
  are general quintics in clock time joined to the current velocity AND acceleration.
  Leg duration: Fitts-like base
  0.9 + 0.45*log2(D/W + 1) + N(0, 0.2) s clipped to [1.5, 4] s (D = path length, W = target
  width), times the operator factor s ~ LogNormal(0, 0.25) (and the style's factor).
* Obstacles and non-target objects block a leg when closer than r + r_gripper + m to the
  straight segment; via = obstacle centre +- normal*(r + r_gripper + m), m ~ N(3 cm, 1 cm)
  (non-target objects: m ~ N(1 cm, 0.3 cm)); side by softmax over path length, beta 10/m.
* Re-planning every N(150, 20) ms (>= 80 ms) from the observed state: the gripper as
  displayed ~delta ago (delta ~ N(120, 15) ms per episode) plus the efference copy of the
  hand commands issued since; the current segment is re-solved as a general quintic from
  (estimate, current velocity, current acceleration) to its knot (in the warped phase for
  the first segment), which reproduces the original plan exactly when there is no error.
  No re-plan in the last 0.2 s of a segment (ballistic end; a quintic over a vanishing
  interval is ill-posed).  Each re-plan re-aims the leg's endpoint in hand units:
  u <- u + 0.1*|u|*eps1 + 1 mm*eps2 (eps ~ N(0, I2)), u = endpoint - estimate; via points
  get the same perturbation once, when the leg is planned (re-drawing them every 150 ms
  made the short via segments jerk).
* Perceived target: the primary movement aims at the target as seen in RViz's perspective
  view, offset by N(0, 0.8 cm) sideways and N(0, 2 cm) in depth (monocular depth is judged
  worse than lateral position); the error shows up at the end of the primary movement.
  Without it the 150 ms re-planning cancels almost every endpoint error and the brief's
  corrective submovement never fires; with it ~12 % of legs need one.
* At a leg's end the predicted endpoint (estimate) is compared with the target; if it misses
  by more than half the target width (object radius / goal radius) a corrective submovement
  of U(150, 250) ms (quintic, no warp, no re-plan) to the target follows; at most 3.
* Hesitation p 0.2 per episode, in the reach leg: the leg clock runs at U(0.1, 0.3) for
  U(0.2, 0.6) s starting at U(0.05, 0.6 - dur/T)*T.
* Goal switch: switch time ~ Exp(0.15 /s) in the reach leg, kept if < 0.6*T; new target
  uniform among the others; new leg (no warp, general quintic from the current velocity and
  acceleration) with duration from the same Fitts rule clipped to [1.0, 4] s.
  initial_target / switch_step (first sample at or after the switch) are stored.
* Pick -> grab -> carry -> release: reaction time U(0.2, 0.5) s still before the reach;
  grab ramp (smoothstep) open level U(0, 0.08) -> U(0.9, 1.0) over U(0.3, 0.6) s; pause
  U(0.1, 0.3) s; carry leg to the goal (with its own detours); release ramp U(0.2, 0.4) s;
  hold U(0.2, 0.5) s; end.  Measured grab = true + N(0, 0.015), clipped to [0, 1], with
  hysteresis enforced so that grab crosses 0.5 exactly once up and once down
  (label/grab_step, label/release_step are stored and agree with hand/grab).
* Groups: "goal_switch" if a switch happened; otherwise by the reach leg's via-points:
  0 -> "direct", 1 -> "detour_left"/"detour_right" (side of the via relative to the
  direction of travel; left = counter-clockwise seen from above), >= 2 -> "two_obstacles".
* Sensor (BRIEF): position = truth + session bias N(0, 5 mm) (per operator session) +
  N(0, sigma(h)), sigma(h) = 0.5 mm*(1 + max(0, h - 250 mm)/100 mm); sample period
  U(14.7, 18.7) ms (16.7 +- 2); Markov dropouts p_loss 0.003/frame, recovery 0.25/frame
  (mean gap 4), the first 3 frames always tracked.
* Via planning checks the detoured polyline once more, so an obstacle that the first
  detour runs into gets its own via.  Non-target objects are blockers too (reach and
  carry).
* Operators: episode e belongs to operator e // 30 (thesis: 16 participants x ~30 episodes).
  rate_hz = 60.0 (nominal; actual periods jitter).
Styles (--style), grounded in human-motion literature
* brief:    the recipe above.
* elderly:  older adult.  Movement time x1.45 (Ketcham et al. 2002; Seidler-Dobrin 1998:
            30-60 % slower), longer deceleration phase -> earlier peak (warp 0.7; Cooke et
            al. 1989), visuomotor delay 165 ms and re-plan 190 ms (slower feedback), motor
            noise 0.14 (Contreras-Vidal 1998), enhanced physiological tremor 0.4 mm rms,
            more corrective submovements (threshold 0.35 width; Pratt et al. 1994),
            waits for visual feedback before correcting, hesitation p 0.3, RT 0.3-0.7 s.
* jittery:  enhanced physiological tremor (fatigue / caffeine, Elble 1990s): 8-12 Hz
            tremor 0.8 mm rms per axis on the hand (phase-jittered, amplitude-modulated),
            motor noise 0.16, faster intermittent corrections (re-plan 100 ms; Miall et
            al. 1993 intermittency), corrective threshold 0.35 width.
* hesitant: uncertain novice.  Hesitation p 0.65 (up to 2 pauses, 0.3-0.9 s), RT 0.4-1.0 s,
            movement time x1.2, switch hazard 0.25 /s, and in half the episodes an initial
            "spatial averaging" reach toward the centroid of the objects before committing
            to the target at U(0.25, 0.5)*T (Chapman et al. 2010; Gallivan et al. 2016):
            aim = centroid of the objects moved 5 cm toward the start; not a goal switch
            (switch_step stays -1, the intent never changed); group from the planned
            start->target detours.
* expert:   practised operator: movement time x0.75, warp 0.9 (more symmetric profile after
            practice), delay 100 ms, motor noise 0.07, tighter clearance m ~ N(2 cm, 0.7 cm),
            sharper side choice (beta 20 /m), hesitation p 0.05, RT 0.15-0.3 s,
            perception error halved.  (elderly: perception error 1.0 / 2.5 cm.)
* laggy:    teleoperation with ~180 ms extra display/network latency (delay 300 ms):
            operators slow down (x1.3; MacKenzie & Ware 1993 lag in Fitts tasks) and adopt
            move-and-wait corrections (wait the delay before judging the endpoint; Sheridan
            & Ferrell 1963), re-plan 200 ms.
* mixed:    one of the six styles above per episode, uniformly (drawn from the episode
            stream).  The style is stored per episode as attribute operator_style
            (and the operator index as operator_id).
CALIBRATION (BRIEF's 65-80 % guard on the goal-posterior baseline, scene choices only)
  First draft (spacing 0.13-0.18, obstacle r 0.03-0.045, r_gripper 4 cm, obstacle
  configurations 0.30/0.45/0.25, single obstacle at 0.40-0.65): 62.5 % (outside).  The
  detour groups sat at chance for the first half of the reach: the via point (clearance
  r_obs + r_gripper + m ~ 10-11 cm) points straight at a neighbour object.  Changed to the
  values documented above (wider spacing, thinner posts, 3.5 cm gripper footprint,
  obstacles later on the path, blocking configurations 0.50/0.35/0.15): ~70 % over seeds
  3, 7, 11, 21 (69-71 %); the baseline itself was not touched.
"""
import argparse
import bisect
import math
import os
import sys
import time

try:
    import numpy as np
    import h5py
except ImportError as exc:  # pragma: no cover
    sys.exit("independent_sim/pick_place.py needs numpy and h5py: run it with /usr/bin/python3 (%s)" % exc)

GENERATOR = "indep-sim_pick_place/1.0"
GAIN = 2.0
R_GRIP = 0.035
GOAL_R = 0.04
NEUTRAL = (0.0, 0.200, 0.0)
EPISODES_PER_OPERATOR = 30
DEG = math.pi / 180.0

BASE = dict(
    dur_factor=1.0, warp=0.8, replan_mean=0.150, replan_sd=0.020,
    delay_mean=0.120, delay_sd=0.015, sdn_k=0.10, sdn_c=0.001,
    corr_dur=(0.15, 0.25), corr_frac=0.5, corr_wait=False,
    hes_p=0.2, hes_rate=(0.1, 0.3), hes_dur=(0.2, 0.6), hes_max=1,
    switch_hazard=0.15, margin=(0.03, 0.01), side_beta=10.0,
    tremor=0.0, rt=(0.2, 0.5), hedge_p=0.0, perc_sd=(0.008, 0.02),
)
STYLES = {
    "brief": {},
    "elderly": dict(dur_factor=1.45, warp=0.7, delay_mean=0.165, replan_mean=0.190,
                    sdn_k=0.14, tremor=0.0004, corr_frac=0.35, corr_wait=True,
                    perc_sd=(0.010, 0.025),
                    hes_p=0.3, rt=(0.3, 0.7)),
    "jittery": dict(tremor=0.0008, sdn_k=0.16, replan_mean=0.100, replan_sd=0.015,
                    corr_frac=0.35),
    "hesitant": dict(hes_p=0.65, hes_max=2, hes_dur=(0.3, 0.9), rt=(0.4, 1.0),
                     dur_factor=1.2, switch_hazard=0.25, hedge_p=0.5, corr_frac=0.35),
    "expert": dict(dur_factor=0.75, warp=0.9, delay_mean=0.100, sdn_k=0.07,
                   margin=(0.02, 0.007), side_beta=20.0, hes_p=0.05, rt=(0.15, 0.3),
                   perc_sd=(0.005, 0.012)),
    "laggy": dict(delay_mean=0.300, delay_sd=0.03, replan_mean=0.200, dur_factor=1.3,
                  corr_wait=True),
}
STYLE_NAMES = list(STYLES)


def style_params(name):
    p = dict(BASE)
    p.update(STYLES[name])
    return p


# ----------------------------------------------------------------------------- geometry
def quintic(p0, v0, a0, p1, v1, a1, h):
    """Coefficients (per axis, 2D) of the general quintic on [0, h]."""
    out = []
    for i in range(2):
        d = p1[i] - p0[i]
        c3 = (20 * d - (8 * v1[i] + 12 * v0[i]) * h - (3 * a0[i] - a1[i]) * h * h) / (2 * h ** 3)
        c4 = (-30 * d + (14 * v1[i] + 16 * v0[i]) * h + (3 * a0[i] - 2 * a1[i]) * h * h) / (2 * h ** 4)
        c5 = (12 * d - 6 * (v1[i] + v0[i]) * h + (a1[i] - a0[i]) * h * h) / (2 * h ** 5)
        out.append((p0[i], v0[i], a0[i] / 2.0, c3, c4, c5))
    return out


def qeval(c, s):
    return tuple(((((k[5] * s + k[4]) * s + k[3]) * s + k[2]) * s + k[1]) * s + k[0] for k in c)


def qderiv(c, s):
    v = tuple((((5 * k[5] * s + 4 * k[4]) * s + 3 * k[3]) * s + 2 * k[2]) * s + k[1] for k in c)
    a = tuple(((20 * k[5] * s + 12 * k[4]) * s + 6 * k[3]) * s + 2 * k[2] for k in c)
    return v, a


def seg_dist(p, a, b):
    """Distance from p to segment a-b and the projection fraction."""
    ab = (b[0] - a[0], b[1] - a[1])
    L2 = ab[0] ** 2 + ab[1] ** 2
    if L2 < 1e-12:
        return math.hypot(p[0] - a[0], p[1] - a[1]), 0.0
    f = ((p[0] - a[0]) * ab[0] + (p[1] - a[1]) * ab[1]) / L2
    fc = min(1.0, max(0.0, f))
    q = (a[0] + fc * ab[0], a[1] + fc * ab[1])
    return math.hypot(p[0] - q[0], p[1] - q[1]), f


def plen(pts):
    return sum(math.hypot(pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]) for i in range(len(pts) - 1))


def plan_vias(a, b, blockers, rng, P):
    """Via points (x, y, side) for the path a->b around blockers (x, y, r, kind).  Blockers
    on the straight segment get a via each (side by softmax over path length); the detoured
    polyline is then checked once more for blockers it now hits (e.g. a second obstacle
    beside the first), which get a via of their own."""
    margins = []
    for (ox, oy, r, kind) in blockers:
        mu, sd = P["margin"] if kind == "obs" else (0.01, 0.003)
        margins.append(r + R_GRIP + max(0.005, rng.normal(mu, sd)))
    used = set()

    def around(p0, p1, prev_end):
        hits = []
        for i, (ox, oy, r, kind) in enumerate(blockers):
            if i in used:
                continue
            d, f = seg_dist((ox, oy), p0, p1)
            if d < margins[i] and 0.02 < f < 0.98:
                hits.append((f, i))
        hits.sort()
        dx, dy = p1[0] - p0[0], p1[1] - p0[1]
        L = math.hypot(dx, dy) or 1.0
        nx, ny = -dy / L, dx / L  # left normal (counter-clockwise)
        out = []
        prev = p0
        for (f, i) in hits:
            ox, oy, c = blockers[i][0], blockers[i][1], margins[i]
            used.add(i)
            left = (ox + nx * c, oy + ny * c)
            right = (ox - nx * c, oy - ny * c)
            Ll = plen([prev, left, p1])
            Lr = plen([prev, right, p1])
            pl = 1.0 / (1.0 + math.exp(-P["side_beta"] * (Lr - Ll)))
            if rng.random() < pl:
                out.append((left[0], left[1], "left"))
                prev = left
            else:
                out.append((right[0], right[1], "right"))
                prev = right
        return out

    vias = around(a, b, a)
    if vias:
        pts = [a] + [(v[0], v[1]) for v in vias] + [b]
        refined = []
        for j in range(len(pts) - 1):
            extra = around(pts[j], pts[j + 1], pts[j])
            refined += extra
            if j < len(vias):
                refined.append(vias[j])
        vias = refined
    return vias


def fitts(D, W, rng):
    return 0.9 + 0.45 * math.log2(D / W + 1.0) + rng.normal(0.0, 0.2)


# ----------------------------------------------------------------------------- scene
def make_scene(rng):
    L = rng.uniform(0.42, 0.55)
    cx = rng.uniform(-0.05, 0.05)
    phi = rng.uniform(-15, 15) * DEG
    sp = rng.uniform(0.18, 0.25)
    ux, uy = math.cos(phi), math.sin(phi)
    K = 3
    objs = []
    for i in range(K):
        o = (i - (K - 1) / 2.0) * sp
        objs.append([cx + o * ux, L + o * uy, 0.0, rng.uniform(0.025, 0.035), rng.uniform(0.10, 0.16)])
    objs = np.array(objs)
    zg = 0.5 * objs[:, 4].min()
    start = (rng.normal(0, 0.01), rng.normal(0, 0.01), zg)
    e = 0.75 * sp
    line = np.array([[objs[0, 0] - e * ux, objs[0, 1] - e * uy, zg],
                     [objs[-1, 0] + e * ux, objs[-1, 1] + e * uy, zg]])
    side = 1.0 if rng.random() < 0.5 else -1.0
    goal = (side * rng.uniform(0.28, 0.38), rng.uniform(0.05, 0.20), 0.0)
    target = int(rng.integers(K))
    T = objs[target]
    u = rng.random()
    cfg = 0 if u < 0.50 else (1 if u < 0.85 else 2)
    obst = []

    def ok(ox, oy, r):
        for o in objs:
            if math.hypot(ox - o[0], oy - o[1]) < r + o[3] + 0.04:
                return False
        for q in obst:
            if math.hypot(ox - q[0], oy - q[1]) < r + q[3] + 0.04:
                return False
        if math.hypot(ox - start[0], oy - start[1]) < r + R_GRIP + 0.04:
            return False
        if math.hypot(ox - goal[0], oy - goal[1]) < r + GOAL_R + 0.04:
            return False
        return True

    dx, dy = T[0] - start[0], T[1] - start[1]
    Ld = math.hypot(dx, dy)
    nx, ny = -dy / Ld, dx / Ld
    fr = [] if cfg == 0 else ([rng.uniform(0.50, 0.75)] if cfg == 1 else
                              [rng.uniform(0.28, 0.40), rng.uniform(0.62, 0.78)])
    sgn = 1.0 if rng.random() < 0.5 else -1.0
    for j, f in enumerate(fr):
        for _ in range(30):
            r = rng.uniform(0.02, 0.035)
            off = rng.uniform(0.0, 0.4) * (r + R_GRIP)
            if cfg == 1:
                off *= sgn
            else:
                off *= sgn * (1 if j == 0 else -1)
            ox, oy = start[0] + f * dx + off * nx, start[1] + f * dy + off * ny
            if ok(ox, oy, r):
                obst.append([ox, oy, 0.0, r, rng.uniform(0.18, 0.25)])
                break
    if rng.random() < 0.6:
        for _ in range(40):
            r = rng.uniform(0.02, 0.035)
            ox, oy = rng.uniform(-0.30, 0.30), rng.uniform(0.12, L - 0.10)
            d, _f = seg_dist((ox, oy), start, (T[0], T[1]))
            if d > r + R_GRIP + 0.12 and ok(ox, oy, r):
                obst.append([ox, oy, 0.0, r, rng.uniform(0.18, 0.25)])
                break
    obst = np.array(obst, dtype=float).reshape(-1, 5)
    return dict(objects=objs, obstacles=obst, start=start, goal=goal, line=line,
                target=target, zg=zg)


# ----------------------------------------------------------------------------- episode
class Episode:
    def __init__(self, seed, ep, style_arg):
        ss = np.random.SeedSequence([seed, ep])
        s_scene, s_motor, s_sensor, s_style = ss.spawn(4)
        self.rs = np.random.default_rng(s_scene)
        self.rm = np.random.default_rng(s_motor)
        rn = np.random.default_rng(s_sensor)
        if style_arg == "mixed":
            self.style = STYLE_NAMES[int(np.random.default_rng(s_style).integers(len(STYLE_NAMES)))]
        else:
            self.style = style_arg
        P = self.P = style_params(self.style)
        op = ep // EPISODES_PER_OPERATOR
        self.op = op
        ro = np.random.default_rng(np.random.SeedSequence([seed, 1_000_000 + op]))
        self.s_op = float(ro.lognormal(0.0, 0.25))
        self.bias = ro.normal(0.0, 0.005, 3).tolist()
        self.kappa = float(ro.uniform(0.2, 0.6))
        self.scene = make_scene(self.rs)
        rm = self.rm
        self.delay = max(0.05, rm.normal(P["delay_mean"], P["delay_sd"]))

        # ---- precomputed sensor-side streams (independent of the motion)
        N = 4000
        dts = rn.uniform(0.0147, 0.0187, N)
        self.t = np.concatenate([[0.0], np.cumsum(dts[:-1])]).tolist()
        self.pn = rn.normal(0.0, 1.0, (N, 3)).tolist()
        self.nn = (rn.normal(0.0, 2 * DEG, (N, 3))).tolist()
        self.dn = (rn.normal(0.0, 2 * DEG, (N, 3))).tolist()
        self.gn = rn.normal(0.0, 0.015, N).tolist()
        self.vre = rn.normal(0.0, 0.02, (N, 3)).tolist()
        lost = np.zeros(N, dtype=bool)
        k = 3
        while True:
            k += int(rn.geometric(0.003))
            if k >= N:
                break
            g = int(rn.geometric(0.25))
            lost[k:k + g] = True
            k += g
        self.lost = lost.tolist()
        # OU processes (hand height drift, yaw/pitch/roll wander) and tremor, per sample
        dtn = 1.0 / 60.0
        def ou(sd, tau, n):
            rho = math.exp(-dtn / tau)
            e = rn.normal(0.0, sd * math.sqrt(1 - rho * rho), n)
            x = np.empty(n)
            acc = rn.normal(0.0, sd)
            for i in range(n):  # cheap scalar recursion, once per episode
                acc = rho * acc + e[i]
                x[i] = acc
            return x
        self.yoff = ou(0.010, 1.5, N).tolist()
        self.yaw_w = ou(2 * DEG, 1.0, N).tolist()
        self.pit_w = ou(3 * DEG, 1.0, N).tolist()
        self.rol_w = ou(3 * DEG, 1.0, N).tolist()
        if P["tremor"] > 0:
            tt = np.array(self.t)
            trem = np.zeros((N, 3))
            for ax in range(3):
                f = rn.uniform(8.0, 12.0)
                ph = rn.uniform(0, 2 * math.pi)
                env = 1.0 + 0.5 * ou(1.0, 0.5, N)
                trem[:, ax] = P["tremor"] * math.sqrt(2) * env * np.sin(2 * math.pi * f * tt + ph
                                                                         + 0.3 * np.cumsum(rn.normal(0, 0.3, N)))
            self.trem = trem.tolist()
        else:
            self.trem = None

        # ---- hand and gripper state
        sc = self.scene
        self.h0 = [NEUTRAL[0] + rm.uniform(-0.08, 0.08), rm.uniform(0.150, 0.300), NEUTRAL[2] + rm.uniform(-0.08, 0.08)]
        self.H = [self.h0[0], self.h0[1], self.h0[2]]  # true hand (no tremor, no height drift)
        self.yaw0 = rm.normal(0.0, 10 * DEG)
        self.pit0 = rm.normal(0.0, 8 * DEG)
        self.rol0 = rm.normal(0.0, 8 * DEG)
        self.g_open = rm.uniform(0.0, 0.08)
        self.g_true = self.g_open
        self.yaw_lp = 0.0
        self.I = [sc["start"][0], sc["start"][1]]      # efference copy of intended gripper xy
        self.E = [sc["start"][0], sc["start"][1]]      # actual gripper xy
        self.rows = []
        self.hist_t, self.hist_E, self.hist_I = [], [], []
        self.k = -1
        self.last = None
        self.pm_prev = None
        self.vm = [0.0, 0.0, 0.0]
        self.Ht_prev = None
        self._emit(first=True)

    # ------------------------------------------------------------------ one sensor frame
    def _emit(self, first=False, dI=(0.0, 0.0)):
        self.k += 1
        k = self.k
        if k >= len(self.t):
            raise RuntimeError("episode too long")
        t = self.t[k]
        dt = t - self.t[k - 1] if k > 0 else 1.0 / 60.0
        self.I[0] += dI[0]
        self.I[1] += dI[1]
        self.H[0] += dI[0] / GAIN
        self.H[2] -= dI[1] / GAIN
        Ht = [self.H[0], self.h0[1] + self.yoff[k], self.H[2]]
        if self.trem is not None:
            tr = self.trem[k]
            Ht = [Ht[0] + tr[0], Ht[1] + tr[1], Ht[2] + tr[2]]
        if self.Ht_prev is None:
            vt = [0.0, 0.0, 0.0]
        else:
            vt = [(Ht[i] - self.Ht_prev[i]) / dt for i in range(3)]
        self.Ht_prev = Ht
        # true orientation
        sp2 = vt[0] ** 2 + vt[2] ** 2
        wgt = sp2 / (sp2 + 0.03 ** 2)
        heading = math.atan2(vt[0], abs(vt[2]) + 1e-9)
        a = 1.0 - math.exp(-dt / 0.3)
        self.yaw_lp += a * (self.kappa * heading * wgt - self.yaw_lp)
        yaw = self.yaw0 + self.yaw_lp + self.yaw_w[k]
        pit = self.pit0 + self.pit_w[k]
        rol = self.rol0 + self.rol_w[k]
        if first or not self.lost[k]:
            s = 0.0005 * (1.0 + max(0.0, Ht[1] - 0.250) / 0.100)
            pn = self.pn[k]
            pm = [Ht[i] + self.bias[i] + s * pn[i] for i in range(3)]
            if self.pm_prev is None:
                vm = [vt[i] + self.vre[k][i] for i in range(3)] if not first else [0.0, 0.0, 0.0]
            else:
                vm = [self.vm[i] + 0.5 * ((pm[i] - self.pm_prev[i]) / dt - self.vm[i]) for i in range(3)]
            self.pm_prev = pm
            self.vm = vm
            # orientation: R = Ry(-yaw) Rx(pit) Rz(rol) applied to palm-down normal and forward dir
            cy, sy = math.cos(-yaw), math.sin(-yaw)
            cp, spi = math.cos(pit), math.sin(pit)
            cr, sr = math.cos(rol), math.sin(rol)
            # Rz(rol)*(0,-1,0) = (sr, -cr, 0); Rx(pit): (x, y c - z s, y s + z c)
            nx_, ny_, nz_ = sr, -cr * cp, -cr * spi
            nx2, nz2 = cy * nx_ + sy * nz_, -sy * nx_ + cy * nz_
            # direction (0,0,-1): Rz no-op; Rx -> (0, spi, -cp); Ry(-yaw)
            dx_, dy_, dz_ = 0.0, spi, -cp
            dx2, dz2 = cy * dx_ + sy * dz_, -sy * dx_ + cy * dz_
            nv = [nx2 + self.nn[k][0], ny_ + self.nn[k][1], nz2 + self.nn[k][2]]
            dv = [dx2 + self.dn[k][0], dy_ + self.dn[k][1], dz2 + self.dn[k][2]]
            nl = math.sqrt(sum(x * x for x in nv))
            nv = [x / nl for x in nv]
            dl = math.sqrt(sum(x * x for x in dv))
            dv = [x / dl for x in dv]
            yaw_m = math.atan2(dv[0], -dv[2])
            g = min(1.0, max(0.0, self.g_true + self.gn[k]))
            row = [pm, vm, nv, yaw_m, g, 1]
            self.last = row
        else:
            self.pm_prev = None
            r = self.last
            row = [r[0], r[1], r[2], r[3], r[4], 0]
        vm = row[1]
        if not first:
            self.E[0] += GAIN * vm[0] * dt
            self.E[1] += GAIN * (-vm[2]) * dt
        row = row + [self.E[0], self.E[1], self.g_true]
        self.rows.append(row)
        self.hist_t.append(t)
        self.hist_E.append((self.E[0], self.E[1]))
        self.hist_I.append((self.I[0], self.I[1]))
        return t

    def now(self):
        return self.t[self.k]

    def estimate(self):
        """Operator's estimate of the gripper now: delayed view + efference copy since."""
        tq = self.now() - self.delay
        j = bisect.bisect_right(self.hist_t, tq) - 1
        if j < 0:
            j = 0
        e, i0 = self.hist_E[j], self.hist_I[j]
        return (e[0] + self.I[0] - i0[0], e[1] + self.I[1] - i0[1])

    def hold(self, dur, grab_to=None):
        t0 = self.now()
        g0 = self.g_true
        while self.now() - t0 < dur:
            t = self.t[self.k + 1]
            if grab_to is not None:
                x = min(1.0, (t - t0) / dur)
                self.g_true = g0 + (grab_to - g0) * x * x * (3 - 2 * x)
            self._emit()
        if grab_to is not None:
            self.g_true = grab_to

    # ------------------------------------------------------------------ legs
    def noisy(self, p, est):
        P, rm = self.P, self.rm
        u = ((p[0] - est[0]) / GAIN, (p[1] - est[1]) / GAIN)
        m = math.hypot(u[0], u[1])
        e1 = rm.normal(0, 1, 2)
        e2 = rm.normal(0, 1, 2)
        u = (u[0] + P["sdn_k"] * m * e1[0] + P["sdn_c"] * e2[0],
             u[1] + P["sdn_k"] * m * e1[1] + P["sdn_c"] * e2[1])
        return (est[0] + GAIN * u[0], est[1] + GAIN * u[1])

    def blockers(self, exclude):
        sc = self.scene
        b = [(o[0], o[1], o[3], "obs") for o in sc["obstacles"]]
        b += [(o[0], o[1], o[3], "obj") for i, o in enumerate(sc["objects"]) if i != exclude]
        return b

    def timing(self, pts, T, warp):
        """Clock time and velocity of each knot for a min-jerk progress along the path:
        arc-length fraction f = mj(w), w = (c/T)^warp; knot velocity along the Catmull-Rom
        direction with the speed that progress law has there."""
        cum = [0.0]
        for i in range(len(pts) - 1):
            cum.append(cum[-1] + math.hypot(pts[i + 1][0] - pts[i][0], pts[i + 1][1] - pts[i][1]))
        L = cum[-1] or 1e-6
        cs, vs = [], []
        for i, p in enumerate(pts):
            f = cum[i] / L
            lo, hi = 0.0, 1.0  # invert mj(w) = f by bisection
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                if 10 * mid ** 3 - 15 * mid ** 4 + 6 * mid ** 5 < f:
                    lo = mid
                else:
                    hi = mid
            w = 0.5 * (lo + hi)
            x = w ** (1.0 / warp)
            cs.append(T * x)
            if i == 0 or i == len(pts) - 1:
                vs.append((0.0, 0.0))
            else:
                dx, dy = pts[i + 1][0] - pts[i - 1][0], pts[i + 1][1] - pts[i - 1][1]
                dn = math.hypot(dx, dy) or 1.0
                sp = L * 30 * w * w * (1 - w) ** 2 * warp * x ** (warp - 1) / T
                vs.append((sp * dx / dn, sp * dy / dn))
        return cs, vs

    def run_leg(self, aim, width, T, warp, vias, v0=(0.0, 0.0), a0=(0.0, 0.0),
                replan=True, hes=None, switch=None):
        """Run one movement of clock duration T through the via points to aim.  Segments are
        general quintics between knots; the first one, when the leg starts from rest, lives
        in the warped phase w = (c/c1)^warp (min-jerk in w).  Re-plans re-solve the current
        segment from the observed state.  switch = leg-relative real time at which the leg
        is abandoned: then the current real-time velocity and acceleration are returned."""
        P, rm = self.P, self.rm
        est = self.estimate()
        vias = [self.noisy((v[0], v[1]), est) for v in vias]
        pts = [est] + vias + [aim]
        cs, vs = self.timing(pts, T, warp)
        n = len(pts) - 1
        from_rest = abs(v0[0]) + abs(v0[1]) < 1e-9
        if not from_rest:
            # a leg joined to a moving state: no warp, knots timed proportionally
            cs, vs = self.timing(pts, T, 1.0)
        seg = {}

        def make(j, c0, p0, v0_, a0_, wmode, w0=0.0, pv_w=None, pa_w=None):
            tgt = self.noisy(pts[j], est_now[0]) if j == n else pts[j]
            D = cs[j] - cs[j - 1]
            if wmode:
                # w-domain: s in [w0, 1], velocities in units of d/dw
                ve = (vs[j][0] * D / warp, vs[j][1] * D / warp)
                h = 1.0 - w0
                if pv_w is None:
                    pv_w, pa_w = (0.0, 0.0), (0.0, 0.0)
                cf = quintic(p0, pv_w, pa_w, tgt, ve, (0.0, 0.0), h)
                seg.update(j=j, w=True, cs=cs[j - 1], D=D, w0=w0, cf=cf, ce=cs[j])
            else:
                h = max(1e-3, cs[j] - c0)
                cf = quintic(p0, v0_, a0_, tgt, vs[j], (0.0, 0.0), h)
                seg.update(j=j, w=False, c0=c0, h=h, cf=cf, ce=cs[j])

        def state(c):
            """plan position, clock-velocity and clock-acceleration at clock c."""
            if seg["w"]:
                D = seg["D"]
                x = min(1.0, max(0.0, (c - seg["cs"]) / D))
                w = x ** warp
                s = w - seg["w0"]
                p = qeval(seg["cf"], s)
                pw, pww = qderiv(seg["cf"], s)
                if x > 0:
                    wc = warp / D * x ** (warp - 1)
                    wcc = warp * (warp - 1) / D ** 2 * x ** (warp - 2)
                else:
                    wc = wcc = 0.0
                v = (pw[0] * wc, pw[1] * wc)
                a = (pww[0] * wc * wc + pw[0] * wcc, pww[1] * wc * wc + pw[1] * wcc)
                return p, v, a, w, pw, pww
            s = min(seg["h"], max(0.0, c - seg["c0"]))
            p = qeval(seg["cf"], s)
            v, a = qderiv(seg["cf"], s)
            return p, v, a, None, None, None

        est_now = [est]
        make(1, 0.0, est, v0, a0, from_rest)
        prev = est
        c = 0.0
        t_leg0 = self.now()
        next_rp = t_leg0 + max(0.08, rm.normal(P["replan_mean"], P["replan_sd"]))
        while True:
            t = self.t[self.k + 1]
            dt = t - self.now()
            rel = t - t_leg0
            if switch is not None and rel >= switch:
                _p, v, a, _w, _pw, _pa = state(c)
                return v, a
            r = 1.0
            if hes is not None:
                for (h0, h1, hr) in hes:
                    if h0 <= rel < h1:
                        r = hr
            if replan and t >= next_rp and (seg["ce"] - c) > 0.2:
                # re-plan the current segment from the observed state
                e = self.estimate()
                est_now[0] = e
                p, v, a, w, pw, pww = state(c)
                if seg["w"]:
                    make(seg["j"], c, e, None, None, True, w0=w, pv_w=pw, pa_w=pww)
                else:
                    make(seg["j"], c, e, v, a, False)
                prev = e
                next_rp = t + max(0.08, rm.normal(P["replan_mean"], P["replan_sd"]))
            c_new = min(T, c + r * dt)
            while c_new >= seg["ce"] and seg["j"] < n:
                # join the next segment with the general quintic from the current state
                p, v, a, _w, _pw, _pa = state(seg["ce"])
                ce = seg["ce"]
                pos_off = (prev[0] - state(c)[0][0], prev[1] - state(c)[0][1])
                est_now[0] = self.estimate()
                make(seg["j"] + 1, ce, (p[0] + pos_off[0], p[1] + pos_off[1]), v, a, False)
            p = state(c_new)[0]
            self._emit(dI=(p[0] - prev[0], p[1] - prev[1]))
            prev = p
            c = c_new
            if c >= T:
                return None

    def reach(self, aim, width, T, warp, vias, v0=(0.0, 0.0), a0=(0.0, 0.0), hes=None, switch=None):
        # the primary movement aims at the target as perceived in the perspective view
        # (depth is misjudged more than lateral position); the error shows at the end
        px, py = self.P["perc_sd"]
        seen = (aim[0] + self.rm.normal(0.0, px), aim[1] + self.rm.normal(0.0, py))
        res = self.run_leg(seen, width, T, warp, vias, v0, a0, True, hes, switch)
        if res is not None:
            return res
        self.correct(aim, width)
        return None

    def correct(self, aim, width):
        P, rm = self.P, self.rm
        for _ in range(3):
            if P["corr_wait"]:
                self.hold(self.delay)
            e = self.estimate()
            if math.hypot(e[0] - aim[0], e[1] - aim[1]) <= P["corr_frac"] * width:
                return
            T = rm.uniform(*P["corr_dur"])
            self.run_leg(aim, width, T, 1.0, [], replan=False)

    def leg_from_estimate(self, objs, target, W, rm, P):
        """Re-plans toward `target` from the operator's current estimate of the gripper:
        the target point, the via points around what blocks it, and the leg's duration."""
        cur = self.estimate()
        Tp = (objs[target][0], objs[target][1])
        vias = plan_vias(cur, Tp, self.blockers(target), rm, P)
        D = plen([cur] + [(v[0], v[1]) for v in vias] + [Tp])
        return Tp, vias, self.leg_T(D, W, lo=1.0)

    def leg_T(self, D, W, lo=1.5):
        return min(4.0, max(lo, fitts(D, W, self.rm))) * self.s_op * self.P["dur_factor"]

    # ------------------------------------------------------------------ whole episode
    def run(self):
        P, rm, sc = self.P, self.rm, self.scene
        objs = sc["objects"]
        target = sc["target"]
        initial = target
        self.hold(rm.uniform(*P["rt"]))
        S = (self.I[0], self.I[1])
        Tp = (objs[target][0], objs[target][1])
        W = 2 * objs[target][3]
        hedge = rm.random() < P["hedge_p"]
        if hedge:
            aim0 = (float(objs[:, 0].mean()), float(objs[:, 1].mean()) - 0.05)
            vias0 = plan_vias(S, aim0, self.blockers(-1), rm, P)
        else:
            aim0 = Tp
        vias = plan_vias(S, Tp, self.blockers(target), rm, P)
        D = plen([S] + [(v[0], v[1]) for v in vias] + [Tp])
        T = self.leg_T(D, W)
        # hesitation windows (leg-relative real time)
        hes = []
        if rm.random() < P["hes_p"]:
            nh = 1 if P["hes_max"] == 1 else int(rm.integers(1, P["hes_max"] + 1))
            for _ in range(nh):
                d = rm.uniform(*P["hes_dur"])
                h0 = rm.uniform(0.05, max(0.06, 0.6 - d / T)) * T
                hes.append((h0, h0 + d, rm.uniform(*P["hes_rate"])))
        # goal switch (hazard in the first 60 % of T)
        tsw = rm.exponential(1.0 / P["switch_hazard"])
        switched = tsw < 0.6 * T and len(objs) > 1
        new_target = None
        if switched:
            others = [i for i in range(len(objs)) if i != target]
            new_target = others[int(rm.integers(len(others)))]
        switch_step = -1
        if hedge:
            tc = rm.uniform(0.25, 0.5) * T
            first_switch = min(tc, tsw) if switched else tc
            res = self.reach(aim0, W, T, P["warp"], vias0, hes=hes, switch=first_switch)
            if switched and tsw <= tc:
                switch_step = self.k + 1
                target = new_target
                switched_done = True
            else:
                switched_done = False
            v0, a0 = res
            Tp, vias_c, T2 = self.leg_from_estimate(objs, target, W, rm, P)
            rem_sw = (tsw - tc) if (switched and not switched_done) else None
            if rem_sw is not None and rem_sw >= 0.6 * T - tc:
                rem_sw = None
                switched = False
            res = self.reach(Tp, W, T2, 1.0, vias_c, v0, a0, switch=rem_sw)
            if res is not None:
                switch_step = self.k + 1
                target = new_target
                v0, a0 = res
                Tp, vias_c, T3 = self.leg_from_estimate(objs, target, W, rm, P)
                self.reach(Tp, W, T3, 1.0, vias_c, v0, a0)
            if not switched:
                switch_step = -1
                target = initial
        else:
            res = self.reach(Tp, W, T, P["warp"], vias, hes=hes, switch=tsw if switched else None)
            if res is not None:
                switch_step = self.k + 1
                target = new_target
                v0, a0 = res
                W = 2 * objs[target][3]
                Tp, vias_c, T2 = self.leg_from_estimate(objs, target, W, rm, P)
                self.reach(Tp, W, T2, 1.0, vias_c, v0, a0)
        if switch_step >= 0:
            group = "goal_switch"
        elif len(vias) == 0:
            group = "direct"
        elif len(vias) == 1:
            group = "detour_" + vias[0][2]
        else:
            group = "two_obstacles"
        # grab
        self.hold(rm.uniform(0.3, 0.6), grab_to=rm.uniform(0.9, 1.0))
        self.hold(rm.uniform(0.1, 0.3))
        # carry
        cur = self.estimate()
        G = (sc["goal"][0], sc["goal"][1])
        vias_g = plan_vias(cur, G, self.blockers(target), rm, P)
        Dg = plen([cur] + [(v[0], v[1]) for v in vias_g] + [G])
        Tg = self.leg_T(Dg, 2 * GOAL_R)
        self.reach(G, 2 * GOAL_R, Tg, P["warp"], vias_g)
        # release and hold
        self.hold(rm.uniform(0.2, 0.4), grab_to=self.g_open)
        self.hold(rm.uniform(0.2, 0.5))
        return self.pack(target, initial, switch_step, group)

    def pack(self, target, initial, switch_step, group):
        rows = self.rows
        T = len(rows)
        pos = np.array([r[0] for r in rows], dtype=np.float32)
        vel = np.array([r[1] for r in rows], dtype=np.float32)
        nor = np.array([r[2] for r in rows], dtype=np.float32)
        yaw = np.array([r[3] for r in rows], dtype=np.float64)
        grab = np.array([r[4] for r in rows], dtype=np.float64)
        trk = np.array([r[5] for r in rows], dtype=np.uint8)
        eff = np.array([[r[6], r[7], self.scene["zg"]] for r in rows], dtype=np.float32)
        gtrue = np.array([r[8] for r in rows])
        # hysteresis on the measured grab: one crossing up, one down
        up = int(np.argmax(gtrue >= 0.5))
        rel_cands = np.nonzero((gtrue < 0.5) & (np.arange(T) > up))[0]
        down = int(rel_cands[0]) if len(rel_cands) else T
        grab[:up] = np.minimum(grab[:up], 0.45)
        grab[up:down] = np.maximum(grab[up:down], 0.55)
        grab[down:] = np.minimum(grab[down:], 0.45)
        # keep "lost" rows identical to the last tracked row after the clamp
        for i in range(1, T):
            if trk[i] == 0:
                grab[i] = grab[i - 1]
        up = int(np.argmax(grab >= 0.5))
        rc = np.nonzero((grab < 0.5) & (np.arange(T) > up))[0]
        down = int(rc[0]) if len(rc) else -1
        eyaw = -(yaw - yaw[0])
        eyaw = (eyaw + math.pi) % (2 * math.pi) - math.pi
        sc = self.scene
        if switch_step >= T:
            switch_step = T - 1
        return dict(
            time=np.array(self.t[:T], dtype=np.float64),
            pos=pos, vel=vel, nor=nor, yaw=yaw.astype(np.float32), grab=grab.astype(np.float32),
            trk=trk, eff=eff, eyaw=eyaw.astype(np.float32),
            objects=sc["objects"].astype(np.float32), obstacles=sc["obstacles"].astype(np.float32),
            start=np.array(sc["start"], dtype=np.float32), goal=np.array(sc["goal"], dtype=np.float32),
            line=sc["line"].astype(np.float32), target=target, initial=initial,
            switch_step=switch_step, group=group, grab_step=up, release_step=down)


# ----------------------------------------------------------------------------- HDF5
def _group(parent, name):
    gcpl = h5py.h5p.create(h5py.h5p.GROUP_CREATE)
    gcpl.set_obj_track_times(False)
    gid = h5py.h5g.create(parent.id, name.encode(), gcpl=gcpl)
    return h5py.Group(gid)


def _ds(g, name, data):
    g.create_dataset(name, data=data, track_times=False)


# schema-v1 groups of an episode: (group, [(dataset, key of the episode dict)])
EPISODE_LAYOUT = [
    ("hand", [("position", "pos"), ("velocity", "vel"), ("palm_normal", "nor"), ("yaw", "yaw"),
              ("grab", "grab"), ("tracked", "trk")]),
    ("effector", [("position", "eff"), ("yaw", "eyaw")]),
    ("scene", [("objects", "objects"), ("obstacles", "obstacles"), ("start", "start"), ("goal", "goal"),
               ("line", "line")]),
]


def write_episode(eg, d, style, op):
    _ds(eg, "time", d["time"])
    for group, fields in EPISODE_LAYOUT:
        g = _group(eg, group)
        for name, key in fields:
            _ds(g, name, d[key])
    lab = _group(eg, "label")
    _ds(lab, "grab_step", np.int64(d["grab_step"]))
    if d["release_step"] >= 0:
        _ds(lab, "release_step", np.int64(d["release_step"]))
    a = eg.attrs
    a["num_samples"] = np.int64(len(d["time"]))
    a["target"] = np.int64(d["target"])
    a["group"] = d["group"]
    a["initial_target"] = np.int64(d["initial"])
    a["switch_step"] = np.int64(d["switch_step"])
    a["operator_style"] = style
    a["operator_id"] = np.int64(op)
    a["complete"] = np.int64(1)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--episodes", type=int, required=True)
    ap.add_argument("--seed", type=int, required=True)
    ap.add_argument("--style", default="brief", choices=STYLE_NAMES + ["mixed"])
    args = ap.parse_args(argv)
    t0 = time.time()
    tmp = "%s.tmp-%d" % (args.out, os.getpid())
    counts = {}
    try:
        with h5py.File(tmp, "w", libver="earliest", track_order=False) as f:
            f.attrs["schema"] = "teleintent.episodes"
            f.attrs["schema_version"] = np.int64(1)
            f.attrs["schema_minor"] = np.int64(0)
            f.attrs["scenario"] = "pick_place"
            f.attrs["rate_hz"] = np.float64(60.0)
            f.attrs["generator"] = "%s style=%s seed=%d" % (GENERATOR, args.style, args.seed)
            eps = _group(f, "episodes")
            for i in range(args.episodes):
                ep = Episode(args.seed, i, args.style)
                d = ep.run()
                eg = _group(eps, "ep_%06d" % i)
                write_episode(eg, d, ep.style, ep.op)
                counts[d["group"]] = counts.get(d["group"], 0) + 1
        os.replace(tmp, args.out)
    except BaseException:
        if os.path.exists(tmp):
            os.remove(tmp)
        raise
    print("wrote %s: %d episodes, groups %s, %.1f s" % (args.out, args.episodes,
          dict(sorted(counts.items())), time.time() - t0))


if __name__ == "__main__":
    main()
