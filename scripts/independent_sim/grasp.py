#!/usr/bin/python3
"""Independent scenario-B ("grasp") episode generator, HDF5 schema v1 (BRIEF section 2).

Written from BRIEF.md sections 2-3 and thesis chapter 3 only, without looking at the
reference simulator.  Run with /usr/bin/python3 (needs numpy + h5py).

    scripts/independent_sim/grasp.py --out FILE.h5 --scenes N --seed S --style {brief,older,noisy_tracking,curved,mixed}

Each scene holds 4 cylinders and yields 8 episodes (object 0..3 x {top, side}); episode
index e = 8*scene + 2*object + (0 top | 1 side), name ep_%06d.  Every episode draws from
its own stream np.random.SeedSequence([seed, 0, e]); scenes from [seed, 1, scene];
operators from [seed, 2, op].  Output is deterministic for a seed (HDF5 time tracking off).

DESIGN CHOICES (everything the BRIEF leaves open) and why
-------------------------------------------------------------------------------------
World frame: x right (operator's right), y forward (away from the operator), z up, table
  plane z = 0 (BRIEF).  The operator sits at y < 0 looking along +y.
Objects (per scene): 4 vertical cylinders, z_base = 0, radius U(2.5, 4.5) cm, height
  U(8, 20) cm (cans / bottles / cups a hand can grasp from top and side), centres in
  x U(-0.20, 0.20), y U(0.34, 0.58) m (a 40 x 24 cm patch in front of the operator, within
  a comfortable reach).  Rejection sampling: surface-to-surface gap >= 8 cm (room for the
  8 cm hand sphere in a side grasp between objects); "not aligned" (thesis 3.1, unlike
  scenario A): the smallest principal std of the 4 centres >= 4 cm; all cylinder corners
  project >= 8 px inside the 360x360 centre crop; every possible contact region (side band
  0.25-0.75 H facing the hand-start region +-55 deg, cap within 1 cm of its centre) is seen
  by the camera without occlusion by another cylinder (otherwise the label pixel's ray would
  hit the wrong object and the BRIEF's ray-cast scoring could never count it correct).  Object order random (index carries no
  position meaning).  No obstacles (M = 0): the thesis' B scene has only graspable objects.
Place goal (scene/goal, required by the schema, no meaning in B): a fixed drop-off point
  (0.30, 0.10, 0.0), identical for all episodes so it cannot leak the target.
Sensor -> world mapping: world = O + k * R * s with R: (sx, sy, sz) -> (sx, -sz, sy)
  (Leap y up -> world z, Leap +z toward operator -> world -y), motion gain k = 1.5 and
  O = (0, 0.12, -0.15) m.  Reason: with gain 1.5 the 40 x 24 cm workspace needs only
  +-13 cm x 10-30 cm of hand travel in front of the sensor (inside the Leap's precise
  cone); sensor height 100 mm <-> table, so the top of a 20 cm object sits at 233 mm,
  i.e. where the BRIEF's sigma(h) starts to grow (250 mm).
Hand start: BRIEF (+-80 mm in sensor x and z, height 150-300 mm), i.e. world x +-0.12,
  y 0.00-0.24, z 0.075-0.30 m, always in front of (operator side of) the objects.
Hand skeleton palm: effector/position = map(reported sensor position) = the virtual palm
  centre the operator sees and steers (so sensor noise and dropouts reach it, as in the
  thesis' Rviz hand).  Palm contact surface sits d_palm = 2 cm from the palm centre along
  the palm normal.  The depth camera sees the hand as a sphere of radius 4 cm about the
  palm centre (thesis Fig. 4.7: "we use a sphere to represent the hand skeleton").
Grasp targets (BRIEF 3): top: contact point uniform in a 5 mm disc about the cap centre,
  palm normal -z tilted N(0, 3 deg), finger direction horizontal along the approach
  azimuth N(0, 10 deg); the path's last 5 cm is exactly vertical (a via point 8 cm above
  the final palm pose, corner rounded with radius <= 3 cm).  side: contact height
  U(0.3, 0.7) H, azimuth = (axis -> hand start) + U(-10, 10) deg, palm normal horizontal
  toward the axis, fingers n x z (right hand, thumb up) rolled N(0, 10 deg); last 3 cm
  horizontal toward the axis.  The planned palm surface ends 5 mm inside the surface
  (a squeezing grasp), so contact is a crossing event, not a tolerance.
Contact: first sample where the skeleton's palm contact point (palm centre + d_palm *
  reported normal) is inside the target cylinder (top: within the cap radius and z <= H;
  side: radial distance <= r and 0 <= z <= H).  label/contact_point = that point projected
  onto the grasped face; label/palm_normal = reported palm normal mapped to world at that
  sample (what the skeleton shows); label/contact_pixel = projection of the contact point
  through the stored K / T_world_cam.
Reach (BRIEF 3): nominal path = polyline start -> [curvature via point] -> [avoidance via
  points] -> pre-grasp -> grasp, corners rounded by quadratic Bezier blends (C1), travelled
  with the minimum-jerk law on arc length, time-warped tau^0.8 (peak speed at ~0.39 T).
  Duration T = U(0.8, 2) s * s_op, s_op ~ LogNormal(0, 0.25) per operator (pool of 6
  operators per file, each episode picks one from its own stream).  Avoidance: if the
  palm (inflated by 3 cm) would pass through a non-target cylinder (or the target outside
  its final approach), a via point is inserted: for top grasps over the object (H + 3 cm +
  m), for side grasps beside it at clearance r + 3 cm + m, m ~ N(3 cm, 1 cm), side chosen
  by softmax(-10/m * path length) (the BRIEF's scenario-A obstacle rule reused).
Re-planning (intermittent control): every U(130, 170) ms the operator estimates the current
  palm as the skeleton seen 120 ms ago (sample at or before t - delay) plus the efference
  copy of the commands issued since, and re-plans: command q(t) = x_nom(t) - e * (1 -
  mj((t - t_k)/max(T - t_k, 0.2 s))), e = x_nom(t_k) - estimate, so the estimated error
  decays smoothly.  Signal-dependent noise u + 0.1|u| eps1 + 1 mm eps2 (Harris & Wolpert
  1998): the BRIEF does not say over what u is measured; here the proportional term acts on
  each frame's command increment (16.7 ms) and the 1 mm floor once per re-planned command
  (spread over its interval with a min-jerk profile).  Applying 0.1|u| to the whole 150 ms
  increment left ~1 cm uncorrected endpoint errors (delay!) and broke "top face +- 5 mm".  After the primary movement: if no contact yet, a corrective
  submovement of U(150, 250) ms to the target (Meyer 1988; if the miss is within half the
  target width, W = 1 cm, the operator pushes 5 mm deeper), at most 4; a (rare) episode
  still without contact is declared in contact at its closest sample.
Hesitation (BRIEF): p = 0.2, nominal clock speed x U(0.1, 0.3) for U(200, 600) ms, starting
  in the first 60 % of T.  Goal switch (BRIEF, applied to B as well): hazard 0.15/s over the
  first 60 % of T, at most one; the initial target is another object with the same grasp
  type; at the switch the nominal cross-fades (min-jerk, 300 ms) into a new leg of duration
  U(0.8, 2) s * s_op toward the final target; stored as initial_target / switch_step.
  The label `target` is the object finally grasped, so the 8 (object, type) per scene stay.
Orientation: start palm ~ down (-z tilted N(0, 8 deg)), fingers forward +- 15 deg; slerp with
  a min-jerk profile reaching the grasp orientation at 0.75 T (T = planned primary end in
  wall time); small decaying wobble (3 deg).  With a goal switch a second slerp starts at the
  switch and converges by max(t_sw + 0.3 s, 0.75 T_end).
Grab: 0 (+ N(0, 0.02) jitter, clipped) until 0.75 T, smoothstep to 1 at the contact sample
  (ramp at least 0.1 s); ~1 during the hold.  Hold U(0.2, 0.5) s after contact, then the
  episode ends (last sample <= t_contact + hold).
Leap sensor model (BRIEF): session bias N(0, 5 mm) per episode on the true hand (each
  episode is its own session here), per-frame N(0, sigma(h)) with sigma(h) = 0.5 mm (1 +
  max(0, h - 250 mm)/100 mm), h = reported height; normal and direction rotated together by
  one rotation of angle N(0, 2 deg) about a random axis; frame period 16.7 ms + U(-2, 2) ms;
  dropouts Markov p_loss 0.003/frame, recovery 1/4 per frame (mean gap 4), rows repeat the
  last tracked values, hand/tracked = 0.  hand/velocity = true velocity + N(0, sigma_v),
  sigma_v = 0.5 * sqrt(2) sigma(h) / 16.7 ms (finite-difference noise halved by the Leap's
  internal smoothing).  hand/yaw = atan2(dir_x, -dir_z) of the reported direction (Leap's
  Vector.yaw); effector/yaw is the same angle in world (atan2(d_x, d_y), 0 = forward).
Depth camera: position (0, -0.30, 0.78) m looking at (0, 0.46, 0.06) (pitch ~43 deg down,
  behind the operator like the thesis' Rviz perspective, so side contacts, which face the
  operator's hand start, face the camera); OpenCV camera frame (x right, y down, z along
  the optical axis); 640x480, hfov 1.047, f = 554.26 px, principal point at the image
  centre (319.5, 239.5) with pixel centres at integer coordinates.  Stored 100x100 image =
  centre 360x360 crop (offset 140, 60) scaled by 100/360: K = [[153.96, 0, 49.5],
  [0, 153.96, 49.5], [0, 0, 1]].  Clip range 0.4-2.0 m (Kinect-class near limit 0.4 m, the
  BRIEF's noise model is fitted from 0.4 m; far 2 m covers the crop's far table edge,
  ~1.6 m).  Depth = distance along the optical axis + N(0, sigma_z), sigma_z = 1.2 mm +
  1.9 mm (z/m - 0.4)^2 + 0.1 mm / sqrt(z/m) * theta^2 / (pi/2 - theta)^2 (the grazing term
  of Nguyen et al. 2012), invalid (0) for theta > 80 deg, no return, or outside the clip
  range; rounded to mm.  Lateral jitter: each pixel samples the scene at its position
  + N(0, 0.5 px) per axis (the static scene is ray-cast once per scene at 2x supersampling,
  the hand sphere is ray-cast per frame with the jittered rays).  Downsampling: every
  full-resolution crop pixel p goes to cell floor(p / 3.6); the cell takes the minimum
  over its valid pixels (0 when none) - no averaging.
Mask: 1 where >= 50 % of the cell's area is a graspable cylinder in the noise-free scene
  WITHOUT the hand (the hand is not an object; objects occlude each other).  Constant over
  an episode, stored per frame as the schema requires.  The hand-free choice keeps the
  label pixel on the target's mask at contact, when the hand covers the contact point.
operator_style (attribute per episode; extra attributes are legal):
  brief          : the BRIEF's recipe as written.
  older          : older-adult operator: durations x U(1.3, 1.6), visuomotor delay 160 ms,
                   signal-dependent gain 0.15, hesitation p = 0.35, earlier velocity peak /
                   longer deceleration (warp exponent 0.7), more corrections (W = 0.6 cm).
                   Older adults move slower with prolonged deceleration and more
                   submovements (Ketcham et al. 2002; Seidler-Dobrin & Stelmach 1998), and
                   slower visual feedback processing.
  noisy_tracking : degraded Leap tracking (sunlight / IR reflections, hand near the edge of
                   the cone): sigma(h) x 2.5, session bias 8 mm, rotation noise 5 deg,
                   p_loss 0.008, mean gap 6 frames (~5 % lost), frame-period jitter +-4 ms (Guna et al.
                   2014 report inconsistent sampling and accuracy degrading away from the
                   sensor; Weichert et al. 2013).
  curved         : curved hand paths: a mid-path via point displaced sideways by
                   N(0, 10 %) and upward by U(0, 12 %) of the reach distance (hand paths
                   of unconstrained reaches are measurably curved, Atkeson & Hollerbach
                   1985; prehension paths arc over the table, Desmurget et al. 1999), plus
                   a slightly later peak (warp 0.9).
  mixed          : each episode draws one of the four above uniformly from its own stream.
Splits: none are written (optional in the schema); group = "o<k>_<top|side>" gives the
  8 strata for a 5-per-stratum test set.
"""
import os
for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")
import argparse
from types import SimpleNamespace
import math
import sys
import time

try:
    import numpy as np
    import h5py
except ImportError as exc:  # pragma: no cover
    sys.exit("independent_sim/grasp.py needs numpy and h5py: run it with /usr/bin/python3 (%s)" % exc)

RATE_HZ = 60.0
DEG = math.pi / 180.0

# ---------------------------------------------------------------- mapping sensor<->world
R_SW = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])  # world = O + K * R_SW @ s
GAIN = 1.5
ORIGIN = np.array([0.0, 0.12, -0.15])


def s2w(s):
    return ORIGIN + GAIN * (s @ R_SW.T)


def w2s(w):
    return ((w - ORIGIN) / GAIN) @ R_SW


def dir_s2w(v):
    return v @ R_SW.T


def dir_w2s(v):
    return v @ R_SW


# ---------------------------------------------------------------- geometry constants
D_PALM = 0.02
R_HAND = 0.04
R_CLEAR = 0.03
PEN = 0.005
GOAL = np.array([0.30, 0.10, 0.0], np.float32)

# ---------------------------------------------------------------- camera
W_IMG, H_IMG, HFOV = 640, 480, 1.047
F_PX = W_IMG / (2.0 * math.tan(HFOV / 2.0))
CX, CY = (W_IMG - 1) / 2.0, (H_IMG - 1) / 2.0
CROP, OUT = 360, 100
X0, Y0 = (W_IMG - CROP) // 2, (H_IMG - CROP) // 2
SCALE = OUT / CROP
CAM_POS = np.array([0.0, -0.30, 0.78])
CAM_LOOK = np.array([0.0, 0.46, 0.06])
NEAR, FAR = 0.4, 2.0
SS = 2  # static supersampling


def camera_pose():
    fwd = CAM_LOOK - CAM_POS
    fwd /= np.linalg.norm(fwd)
    right = np.cross(fwd, [0, 0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(fwd, right)
    Rwc = np.stack([right, down, fwd], axis=1)  # columns: cam axes in world
    T = np.eye(4)
    T[:3, :3] = Rwc
    T[:3, 3] = CAM_POS
    return Rwc, T


RWC, T_WORLD_CAM = camera_pose()
K_STORED = np.array([[F_PX * SCALE, 0, (CX + 0.5 - X0) * SCALE - 0.5],
                     [0, F_PX * SCALE, (CY + 0.5 - Y0) * SCALE - 0.5],
                     [0, 0, 1.0]])


def project_full(p):
    """world points (...,3) -> full-res pixel (u, v) and depth."""
    pc = (p - CAM_POS) @ RWC
    return F_PX * pc[..., 0] / pc[..., 2] + CX, F_PX * pc[..., 1] / pc[..., 2] + CY, pc[..., 2]


def project_stored(p):
    pc = (np.asarray(p, float) - CAM_POS) @ RWC
    uvw = pc @ K_STORED.T
    return uvw[..., :2] / uvw[..., 2:3]


def rays_world(u, v):
    """unnormalised world ray directions with unit optical-axis component."""
    dc = np.stack([(u - CX) / F_PX, (v - CY) / F_PX, np.ones_like(u)], axis=-1)
    return dc @ RWC.T


# pooling index starts: full crop pixel p -> cell floor(p/3.6)
_CELL = (np.arange(CROP) * OUT) // CROP
POOL_STARTS = np.searchsorted(_CELL, np.arange(OUT))
POOL_COUNTS = np.diff(np.append(POOL_STARTS, CROP))


def render_static(objects):
    """ray-cast table + cylinders at SS x supersampling over the crop.
    returns depth (t along optical axis), incidence angle, object id (-1 table, -2 none)."""
    n = CROP * SS
    a = np.arange(n)
    uc = X0 + (a - (SS - 1) / 2.0) / SS  # full-res coordinate of ss sample centres
    vc = Y0 + (a - (SS - 1) / 2.0) / SS
    U, V = np.meshgrid(uc, vc)
    d = rays_world(U, V)
    dn = np.linalg.norm(d, axis=-1)
    C = CAM_POS
    depth = np.full(U.shape, np.inf)
    cos_i = np.zeros(U.shape)
    oid = np.full(U.shape, -2, np.int8)
    # table
    with np.errstate(divide="ignore", invalid="ignore"):
        t = -C[2] / d[..., 2]
    ok = (d[..., 2] < 0) & (t > 0)
    depth[ok] = t[ok]
    cos_i[ok] = np.abs(d[..., 2][ok]) / dn[ok]
    oid[ok] = -1
    for k, (ox, oy, zb, r, h) in enumerate(objects):
        # side
        px, py = C[0] - ox, C[1] - oy
        A = d[..., 0] ** 2 + d[..., 1] ** 2
        B = 2 * (px * d[..., 0] + py * d[..., 1])
        Cc = px * px + py * py - r * r
        disc = B * B - 4 * A * Cc
        hit = disc > 0
        sq = np.sqrt(np.where(hit, disc, 0))
        t1 = (-B - sq) / (2 * A)
        z1 = C[2] + t1 * d[..., 2]
        side = hit & (t1 > 0) & (z1 >= zb) & (z1 <= zb + h) & (t1 < depth)
        if side.any():
            hx = px + t1 * d[..., 0]
            hy = py + t1 * d[..., 1]
            ci = np.abs(hx * d[..., 0] + hy * d[..., 1]) / (r * dn)
            depth[side] = t1[side]
            cos_i[side] = ci[side]
            oid[side] = k
        # top cap
        with np.errstate(divide="ignore", invalid="ignore"):
            tc = (zb + h - C[2]) / d[..., 2]
        cx_ = px + tc * d[..., 0]
        cy_ = py + tc * d[..., 1]
        cap = (d[..., 2] < 0) & (tc > 0) & (cx_ * cx_ + cy_ * cy_ <= r * r) & (tc < depth)
        depth[cap] = tc[cap]
        cos_i[cap] = np.abs(d[..., 2][cap]) / dn[cap]
        oid[cap] = k
    theta = np.arccos(np.clip(cos_i, 0, 1))
    depth[~np.isfinite(depth)] = 0.0
    return depth.astype(np.float32), theta.astype(np.float32), oid


def static_mask(oid, nobj):
    """mask (100,100) by >= 50 % object area, and per-cell dominant object (-1 none)."""
    blocks = oid.reshape(CROP, SS, CROP, SS)
    fr = np.zeros((nobj, OUT, OUT))
    area = np.outer(POOL_COUNTS, POOL_COUNTS).astype(float)
    for k in range(nobj):
        f = (blocks == k).mean(axis=(1, 3))
        s = np.add.reduceat(np.add.reduceat(f, POOL_STARTS, axis=0), POOL_STARTS, axis=1)
        fr[k] = s / area
    tot = fr.sum(0)
    mask = (tot >= 0.5).astype(np.uint8)
    cell_obj = np.where(mask == 1, fr.argmax(0), -1)
    return mask, cell_obj


class FrameRenderer:
    def __init__(self, static):
        self.z, self.th, _ = static
        ii = np.arange(CROP, dtype=np.float32)
        self.I, self.J = np.meshgrid(ii, ii)  # crop-local col, row
        self.nss = CROP * SS

    def render(self, rng, hand_c):
        du = rng.standard_normal((CROP, CROP), dtype=np.float32) * 0.5
        dv = rng.standard_normal((CROP, CROP), dtype=np.float32) * 0.5
        uj = self.I + du
        vj = self.J + dv
        a = np.clip(np.rint(SS * uj + (SS - 1) / 2.0), 0, self.nss - 1).astype(np.intp)
        b = np.clip(np.rint(SS * vj + (SS - 1) / 2.0), 0, self.nss - 1).astype(np.intp)
        z = self.z[b, a]
        th = self.th[b, a]
        # hand sphere, only inside its image bounding box
        u0, v0, zc = project_full(hand_c)
        if zc > 0.05:
            rad = F_PX * R_HAND / max(zc - R_HAND, 0.05) * 1.3 + 3
            c0 = int(max(0, math.floor(u0 - X0 - rad)))
            c1 = int(min(CROP, math.ceil(u0 - X0 + rad) + 1))
            r0 = int(max(0, math.floor(v0 - Y0 - rad)))
            r1 = int(min(CROP, math.ceil(v0 - Y0 + rad) + 1))
            if c1 > c0 and r1 > r0:
                sl = (slice(r0, r1), slice(c0, c1))
                d = rays_world(uj[sl].astype(float) + X0, vj[sl].astype(float) + Y0)
                oc = CAM_POS - hand_c
                dd = (d * d).sum(-1)
                bb = d @ oc
                cc = oc @ oc - R_HAND * R_HAND
                disc = bb * bb - dd * cc
                hit = disc > 0
                t = (-bb - np.sqrt(np.where(hit, disc, 0))) / dd
                zsub = z[sl]
                hit &= (t > 0) & ((zsub == 0) | (t < zsub))
                if hit.any():
                    p = CAM_POS + t[..., None] * d
                    nrm = (p - hand_c) / R_HAND
                    ci = np.abs((nrm * d).sum(-1)) / np.sqrt(dd)
                    zsub[hit] = t[hit]
                    thsub = th[sl]
                    thsub[hit] = np.arccos(np.clip(ci[hit], 0, 1))
        valid = (z > 0) & (th <= 80 * DEG)
        zs = np.where(valid, z, 1.0)
        ths = np.minimum(th, 80 * DEG)
        sig = 0.0012 + 0.0019 * (zs - 0.4) ** 2 + 0.0001 / np.sqrt(zs) * ths ** 2 / (math.pi / 2 - ths) ** 2
        zn = zs + sig * rng.standard_normal((CROP, CROP), dtype=np.float32)
        valid &= (zn >= NEAR) & (zn <= FAR)
        mm = np.where(valid, np.rint(zn * 1000.0), 65535).astype(np.uint16)
        m = np.minimum.reduceat(np.minimum.reduceat(mm, POOL_STARTS, axis=0), POOL_STARTS, axis=1)
        m[m == 65535] = 0
        return m


# ---------------------------------------------------------------- scenes
def first_hit_ok(objects, k, pts):
    """True where the camera ray to surface points pts of object k hits no other cylinder first."""
    d = pts - CAM_POS
    tp = np.ones(len(pts))
    ok = np.ones(len(pts), bool)
    for j, (ox, oy, zb, r, h) in enumerate(objects):
        if j == k:
            continue
        px, py = CAM_POS[0] - ox, CAM_POS[1] - oy
        A = d[:, 0] ** 2 + d[:, 1] ** 2
        B = 2 * (px * d[:, 0] + py * d[:, 1])
        Cc = px * px + py * py - r * r
        disc = B * B - 4 * A * Cc
        sq = np.sqrt(np.maximum(disc, 0))
        t1 = (-B - sq) / (2 * A)
        z1 = CAM_POS[2] + t1 * d[:, 2]
        ok &= ~((disc > 0) & (t1 > 0) & (t1 < tp) & (z1 >= zb) & (z1 <= zb + h))
        tc = (zb + h - CAM_POS[2]) / d[:, 2]
        cx_, cy_ = px + tc * d[:, 0], py + tc * d[:, 1]
        ok &= ~((tc > 0) & (tc < tp) & (cx_ ** 2 + cy_ ** 2 <= r * r))
    return ok


def contacts_visible(objects):
    """every possible contact region must be seen unoccluded by the camera: the side band
    (0.25-0.75 H) facing the hand-start region (+-45 deg about the direction to its centre,
    plus the +-10 deg grasp spread) and the top cap within 1 cm of the centre."""
    start_c = s2w(np.array([0.0, 0.225, 0.0]))
    for k, (ox, oy, zb, r, h) in enumerate(objects):
        base = math.atan2(start_c[1] - oy, start_c[0] - ox)
        az = base + np.linspace(-55, 55, 12) * DEG
        pts = [np.stack([ox + r * np.cos(az), oy + r * np.sin(az), np.full(12, zb + f * h)], 1)
               for f in (0.25, 0.5, 0.75)]
        ca = np.linspace(0, 2 * math.pi, 8, endpoint=False)
        pts.append(np.stack([ox + 0.01 * np.cos(ca), oy + 0.01 * np.sin(ca), np.full(8, zb + h)], 1))
        pts.append(np.array([[ox, oy, zb + h]]))
        if not first_hit_ok(objects, k, np.concatenate(pts)).all():
            return False
    return True


def sample_scene(rng):
    for _ in range(10000):
        r = rng.uniform(0.025, 0.045, 4)
        h = rng.uniform(0.08, 0.20, 4)
        x = rng.uniform(-0.20, 0.20, 4)
        y = rng.uniform(0.34, 0.58, 4)
        ok = True
        for i in range(4):
            for j in range(i):
                if math.hypot(x[i] - x[j], y[i] - y[j]) - r[i] - r[j] < 0.08:
                    ok = False
        if not ok:
            continue
        P = np.stack([x, y], 1)
        sv = np.linalg.svd(P - P.mean(0), compute_uv=False)
        if sv[-1] / 2.0 < 0.04:
            continue
        # visibility: 16 rim points at base and top of each cylinder inside the crop
        ang = np.linspace(0, 2 * math.pi, 16, endpoint=False)
        pts = []
        for i in range(4):
            for z in (0.0, h[i]):
                pts.append(np.stack([x[i] + r[i] * np.cos(ang), y[i] + r[i] * np.sin(ang),
                                     np.full(16, z)], 1))
        u, v, _ = project_full(np.concatenate(pts))
        m = 8
        if u.min() < X0 + m or u.max() > X0 + CROP - m or v.min() < Y0 + m or v.max() > Y0 + CROP - m:
            continue
        objs = np.stack([x, y, np.zeros(4), r, h], 1)
        if not contacts_visible(objs):
            continue
        return objs
    raise RuntimeError("scene sampling failed")


# ---------------------------------------------------------------- styles / operators
BASE_STYLE = dict(dur=(1.0, 1.0), delay=0.120, sd_gain=0.10, sd_const=0.001, hes_p=0.2,
                  warp=0.8, width=0.01, curve_lat=0.0, curve_up=(0.0, 0.0),
                  pos_sd_mult=1.0, bias_sd=0.005, rot_sd=2.0 * DEG, p_loss=0.003, gap=4.0,
                  dt_jit=0.002)
STYLES = {
    "brief": {},
    "older": dict(dur=(1.3, 1.6), delay=0.160, sd_gain=0.15, hes_p=0.35, warp=0.7, width=0.006),
    "noisy_tracking": dict(pos_sd_mult=2.5, bias_sd=0.008, rot_sd=5.0 * DEG, p_loss=0.008,
                           gap=6.0, dt_jit=0.004),
    "curved": dict(curve_lat=0.10, curve_up=(0.0, 0.12), warp=0.9),
}
N_OPERATORS = 6


def style_params(name):
    p = dict(BASE_STYLE)
    p.update(STYLES[name])
    return p


# ---------------------------------------------------------------- motion helpers
def mj(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * x * (10 - 15 * x + 6 * x * x)


def rodrigues(axis, ang):
    axis = np.asarray(axis, float)
    n = np.linalg.norm(axis)
    if n < 1e-12 or abs(ang) < 1e-12:
        return np.eye(3)
    k = axis / n
    Kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(ang) * Kx + (1 - math.cos(ang)) * Kx @ Kx


def log_rot(Rm):
    c = np.clip((np.trace(Rm) - 1) / 2, -1, 1)
    ang = math.acos(c)
    if ang < 1e-9:
        return np.zeros(3)
    if abs(math.pi - ang) < 1e-6:
        w, V = np.linalg.eigh((Rm + Rm.T) / 2)
        return V[:, -1] * ang
    v = np.array([Rm[2, 1] - Rm[1, 2], Rm[0, 2] - Rm[2, 0], Rm[1, 0] - Rm[0, 1]])
    return v / (2 * math.sin(ang)) * ang


def frame_from(n, d):
    n = n / np.linalg.norm(n)
    d = d - (d @ n) * n
    d /= np.linalg.norm(d)
    return np.stack([d, n, np.cross(d, n)], 1)


def rand_rot(rng, sd):
    ax = rng.standard_normal(3)
    return rodrigues(ax, rng.normal(0, sd))


class Path:
    """polyline through waypoints, corners rounded by quadratic Bezier blends."""

    def __init__(self, wps, max_blend):
        wps = [np.asarray(w, float) for w in wps]
        pts = [wps[0]]
        for i in range(1, len(wps) - 1):
            a, b, c = wps[i - 1], wps[i], wps[i + 1]
            l1, l2 = np.linalg.norm(b - a), np.linalg.norm(c - b)
            if l1 < 1e-9 or l2 < 1e-9:
                continue
            rho = min(max_blend[i], 0.45 * l1, 0.45 * l2)
            A = b - rho * (b - a) / l1
            B = b + rho * (c - b) / l2
            s = np.linspace(0, 1, 24)[:, None]
            pts.extend(list((1 - s) ** 2 * A + 2 * s * (1 - s) * b + s * s * B))
        pts.append(wps[-1])
        P = np.array(pts)
        # densify straight parts
        dense = [P[0]]
        for i in range(1, len(P)):
            seg = np.linalg.norm(P[i] - P[i - 1])
            nstep = max(1, int(seg / 0.004))
            s = np.linspace(0, 1, nstep + 1)[1:, None]
            dense.extend(list(P[i - 1] + s * (P[i] - P[i - 1])))
        self.P = np.array(dense)
        seg = np.linalg.norm(np.diff(self.P, axis=0), axis=1)
        self.s = np.concatenate([[0], np.cumsum(seg)])
        self.L = self.s[-1]

    def at(self, frac):
        q = np.clip(frac, 0, 1) * self.L
        return np.stack([np.interp(q, self.s, self.P[:, k]) for k in range(3)], -1)


def grasp_target(rng, obj, gtype, start):
    ox, oy, zb, r, h = obj
    axis = np.array([ox, oy])
    if gtype == 0:
        rr = 0.005 * math.sqrt(rng.uniform())
        ph = rng.uniform(0, 2 * math.pi)
        c = np.array([ox + rr * math.cos(ph), oy + rr * math.sin(ph), zb + h])
        n = rand_rot(rng, 3 * DEG) @ np.array([0, 0, -1.0])
        psi = math.atan2(oy - start[1], ox - start[0]) + rng.normal(0, 10 * DEG)
        d = np.array([math.cos(psi), math.sin(psi), 0.0])
        P = c - n * (D_PALM - PEN)
        pre = P + np.array([0, 0, 0.08])
        appr_len = 0.08
    else:
        phi = math.atan2(start[1] - oy, start[0] - ox) + rng.uniform(-10, 10) * DEG
        radial = np.array([math.cos(phi), math.sin(phi), 0.0])
        z = zb + rng.uniform(0.3, 0.7) * h
        c = np.array([ox, oy, z]) + r * radial
        n = -radial
        d = np.cross(n, [0, 0, 1.0])
        d = rodrigues(n, rng.normal(0, 10 * DEG)) @ d
        P = c - n * (D_PALM - PEN)
        pre = P - n * 0.06
        appr_len = 0.06
    return dict(c=c, n=n, d=d, P=P, pre=pre, appr=appr_len, R=frame_from(n, d))


def penetration(path, objects, target, gtype, appr):
    """deepest inflated-cylinder penetration: (depth, obj, index) or None."""
    P = path.P
    from_end = path.L - path.s
    worst = None
    for j, (ox, oy, zb, r, h) in enumerate(objects):
        sel = np.ones(len(P), bool)
        if j == target:
            sel = from_end > appr + 0.03
        dxy = np.hypot(P[:, 0] - ox, P[:, 1] - oy)
        pen = (r + R_CLEAR) - dxy
        inside = sel & (pen > 0) & (P[:, 2] < zb + h + R_CLEAR)
        if inside.any():
            i = int(np.argmax(np.where(inside, pen, -1)))
            if worst is None or pen[i] > worst[0]:
                worst = (pen[i], j, i)
    return worst


def build_path(rng, sp, objects, target, gtype, start, tg):
    wps = [start]
    blend = [0.0]
    dist = np.linalg.norm(tg["pre"] - start)
    if sp["curve_lat"] > 0:
        dirh = tg["pre"] - start
        lat = np.cross(dirh, [0, 0, 1.0])
        lat /= max(np.linalg.norm(lat), 1e-9)
        mid = 0.5 * (start + tg["pre"]) + lat * rng.normal(0, sp["curve_lat"]) * dist \
            + np.array([0, 0, 1.0]) * rng.uniform(*sp["curve_up"]) * dist
        wps.append(mid)
        blend.append(0.5 * dist)
    wps += [tg["pre"], tg["P"]]
    blend += [0.03, 0.0]
    for _ in range(4):
        path = Path(wps, blend)
        w = penetration(path, objects, target, gtype, tg["appr"])
        if w is None:
            return path, wps
        _, j, i = w
        ox, oy, zb, r, h = objects[j]
        # which waypoint segment holds dense point i: locate by arc length
        q = path.s[i]
        cum = np.concatenate([[0], np.cumsum([np.linalg.norm(wps[k + 1] - wps[k]) for k in range(len(wps) - 1)])])
        seg = int(np.clip(np.searchsorted(cum, q * cum[-1] / path.L) - 1, 0, len(wps) - 2))
        seg = min(seg, len(wps) - 3) if len(wps) >= 3 else seg
        m = max(0.01, rng.normal(0.03, 0.01))
        p = path.P[i].copy()
        if gtype == 0:
            via = np.array([p[0], p[1], zb + h + R_CLEAR + m])
            cand = [via]
        else:
            tdir = path.P[min(i + 1, len(path.P) - 1)] - path.P[max(i - 1, 0)]
            lat = np.cross(tdir, [0, 0, 1.0])
            lat[2] = 0
            lat /= max(np.linalg.norm(lat), 1e-9)
            cl = r + R_CLEAR + m
            cand = [np.array([ox, oy, p[2]]) + sgn * cl * lat for sgn in (1, -1)]
        lens = []
        for cv in cand:
            w2 = wps[:seg + 1] + [cv] + wps[seg + 1:]
            lens.append(sum(np.linalg.norm(w2[k + 1] - w2[k]) for k in range(len(w2) - 1)))
        lens = np.array(lens)
        pr = np.exp(-10.0 * (lens - lens.min()))
        pr /= pr.sum()
        ci = int(rng.choice(len(cand), p=pr))
        wps = wps[:seg + 1] + [cand[ci]] + wps[seg + 1:]
        blend = blend[:seg + 1] + [0.04] + blend[seg + 1:]
    return Path(wps, blend), wps


# ---------------------------------------------------------------- episode simulation
def palm_in_contact(target, gtype, cp):
    """Whether the palm contact point cp is inside the target cylinder's grasped region:
    the top (within 3 cm below the cap) for a top grasp, the side for a side grasp."""
    ox, oy, zb, r, hh = target
    rad = math.hypot(cp[0] - ox, cp[1] - oy)
    inside = rad <= r and zb <= cp[2] <= zb + hh
    if gtype == 0:
        inside = inside and cp[2] >= zb + hh - 0.03
    return inside


def read_sensor(rng, sp, i, lost, s_nf, sig, Ro, x_true, times, tracked, rep_s, rep_v, rep_n, rep_d):
    """Sample i of the Leap-class sensor into the rep_* rows: a lost frame repeats the last
    row (its noise still drawn, so the stream stays aligned); a tracked one adds position,
    velocity and rotation noise to the truth."""
    if lost:
        tracked[i] = 0
        rep_s[i], rep_v[i], rep_n[i], rep_d[i] = rep_s[i - 1], rep_v[i - 1], rep_n[i - 1], rep_d[i - 1]
        rng.standard_normal(9)
        return
    rep_s[i] = s_nf + rng.normal(0, sig, 3)
    if i > 0:
        v_true = (x_true[i] - x_true[i - 1]) / (times[i] - times[i - 1])
    else:
        v_true = np.zeros(3)
    sig_v = 0.5 * math.sqrt(2) * sig / (1 / RATE_HZ)
    rep_v[i] = dir_w2s(v_true) / GAIN + rng.normal(0, sig_v, 3)
    Rn = rand_rot(rng, sp["rot_sd"])
    rep_n[i] = Rn @ dir_w2s(Ro[:, 1])
    rep_d[i] = Rn @ dir_w2s(Ro[:, 0])


def plan_reach(rng, objects, obj, gtype, sp, s_op):
    """The episode's plan: hand start, reach timing, goal switch, hesitation, the nominal
    palm path and the orientation schedule (random draws in the order the episode makes them)."""
    # hand start (true, sensor frame) + session bias
    s_true0 = np.array([rng.uniform(-0.08, 0.08), rng.uniform(0.15, 0.30), rng.uniform(-0.08, 0.08)])
    bias = rng.normal(0, sp["bias_sd"], 3)
    x0 = s2w(s_true0 + bias)
    dur_f = rng.uniform(*sp["dur"])
    T1 = rng.uniform(0.8, 2.0) * s_op * dur_f
    # goal switch
    t_sw_draw = rng.exponential(1 / 0.15)
    switch = t_sw_draw < 0.6 * T1
    init_obj = int(rng.choice([k for k in range(4) if k != obj])) if switch else obj
    tg_final = grasp_target(rng, objects[obj], gtype, x0)
    # hesitation on leg 1 clock
    hes = rng.uniform() < sp["hes_p"]
    d_h = rng.uniform(0.2, 0.6)
    kap = rng.uniform(0.1, 0.3)
    t_h = rng.uniform(0, max(0.6 * T1 - d_h, 0.0)) if hes else 0.0
    if not hes:
        d_h = 0.0
    T1_wall = T1 + d_h * (1 - kap)
    warp = sp["warp"]

    def clock1(t):
        return t - (1 - kap) * np.clip(t - t_h, 0, d_h)

    if switch:
        tg_init = grasp_target(rng, objects[init_obj], gtype, x0)
        path1, _ = build_path(rng, sp, objects, init_obj, gtype, x0, tg_init)
        t_sw = t_sw_draw if not hes else t_sw_draw  # wall time
        x_sw = path1.at(mj(np.clip(clock1(t_sw) / T1, 0, 1) ** warp))
        T2 = rng.uniform(0.8, 2.0) * s_op * dur_f
        path2, _ = build_path(rng, sp, objects, obj, gtype, x_sw, tg_final)
        T_end = t_sw + T2
    else:
        tg_init = tg_final
        path1, _ = build_path(rng, sp, objects, obj, gtype, x0, tg_final)
        t_sw, T2, path2 = None, None, None
        T_end = T1_wall

    def nominal(t):
        t = np.asarray(t, float)
        x1 = path1.at(mj(np.clip(clock1(t) / T1, 0, 1) ** warp))
        if not switch:
            return x1
        x2 = path2.at(mj(np.clip((t - t_sw) / T2, 0, 1) ** warp))
        b = mj((t - t_sw) / 0.3)[..., None] if np.ndim(t) else mj((t - t_sw) / 0.3)
        return (1 - b) * x1 + b * x2

    target_P = [tg_final["P"].copy()]

    # orientation schedule
    n0 = rand_rot(rng, 8 * DEG) @ np.array([0, 0, -1.0])
    yaw0 = rng.uniform(-15, 15) * DEG
    R0 = frame_from(n0, np.array([math.sin(yaw0), math.cos(yaw0), 0.0]))
    Rinit = tg_init["R"]
    w1 = log_rot(R0.T @ Rinit)
    t_conv1 = 0.75 * (T1_wall if switch else T_end)
    wob_f = rng.uniform(0.5, 1.5, 3)
    wob_p = rng.uniform(0, 2 * math.pi, 3)

    def orient(t):
        R = R0 @ rodrigues(w1, float(mj(t / t_conv1)) * np.linalg.norm(w1)) if np.linalg.norm(w1) > 0 else R0.copy()
        if switch and t > t_sw:
            Rs = R0 @ rodrigues(w1, float(mj(t_sw / t_conv1)) * np.linalg.norm(w1))
            w2 = log_rot(Rs.T @ tg_final["R"])
            tc2 = max(t_sw + 0.3, 0.75 * T_end)
            R = Rs @ rodrigues(w2, float(mj((t - t_sw) / (tc2 - t_sw))) * np.linalg.norm(w2))
            conv = float(mj(t / tc2))
        else:
            conv = float(mj(t / t_conv1))
        amp = 3 * DEG * (1 - conv)
        wob = amp * np.sin(2 * math.pi * wob_f * t + wob_p)
        return rodrigues(wob, np.linalg.norm(wob)) @ R
    return SimpleNamespace(x0=x0, T_end=T_end, nominal=nominal, orient=orient, tg_final=tg_final,
                           target_P=target_P, switch=switch, t_sw=t_sw, init_obj=init_obj, hes=hes)


def simulate_episode(ep_rng, scene, obj, gtype, sp, s_op):
    objects = scene
    rng = ep_rng
    plan = plan_reach(rng, objects, obj, gtype, sp, s_op)
    x0, T_end, nominal, orient = plan.x0, plan.T_end, plan.nominal, plan.orient
    tg_final, target_P, switch, t_sw = plan.tg_final, plan.target_P, plan.switch, plan.t_sw

    # sample times
    t_max = T_end + 4.0
    n_max = int(t_max * RATE_HZ * 1.3) + 10
    dts = 1.0 / RATE_HZ + rng.uniform(-sp["dt_jit"], sp["dt_jit"], n_max)
    times = np.concatenate([[0.0], np.cumsum(dts)])[:n_max]

    # state arrays
    x_true = np.zeros((n_max, 3))
    x_cmd = np.zeros((n_max, 3))
    rep_s = np.zeros((n_max, 3))
    rep_v = np.zeros((n_max, 3))
    rep_n = np.zeros((n_max, 3))
    rep_d = np.zeros((n_max, 3))
    tracked = np.ones(n_max, np.uint8)
    eff = np.zeros((n_max, 3))
    effn = np.zeros((n_max, 3))
    contact = None
    lost = False

    # replanning state
    delay = sp["delay"]
    seg_t0, seg_t1 = 0.0, 0.0
    q_e, q_t0, q_span = np.zeros(3), 0.0, 1.0
    q_kind = "primary"
    q_from, q_to = None, None
    seg_noise = np.zeros(3)
    seg_x0 = x0.copy()
    seg_c0 = x0.copy()
    seg_q0 = None
    n_corr = 0
    hold_pos = None

    def q_eval(t):
        if q_kind == "primary":
            h = 1 - mj((t - q_t0) / q_span)
            return nominal(t) - q_e * h
        if q_kind == "corr":
            return q_to - (q_to - q_from) * (1 - mj((t - q_t0) / q_span))
        return hold_pos

    def replan(k_idx, t_k, x_now_true, c_now):
        nonlocal q_e, q_t0, q_span, q_kind, q_from, q_to, seg_t0, seg_t1, seg_noise, seg_x0, seg_c0, seg_q0, n_corr, hold_pos
        # delayed observation (samples before k_idx only) + efference copy of later commands
        j = int(np.searchsorted(times[:k_idx], t_k - delay, side="right") - 1)
        est = eff[j] + (c_now - x_cmd[j]) if j >= 0 else c_now.copy()
        nxt = t_k + rng.uniform(0.13, 0.17)
        if contact is not None:
            q_kind = "hold"
            hold_pos = est.copy()
        elif t_k < T_end - 0.05:
            q_kind = "primary"
            q_t0 = t_k
            q_span = max(T_end - t_k, 0.2)
            q_e = nominal(t_k) - est
        else:
            miss = np.linalg.norm(est - target_P[0])
            if q_kind == "corr" and t_k < q_t0 + q_span:
                pass  # finish the corrective submovement already under way
            else:
                if miss <= sp["width"] / 2:
                    # on target but not touching: push 5 mm deeper along the palm normal
                    target_P[0] = target_P[0] + tg_final["n"] * 0.005
                q_kind = "corr"
                q_from = est.copy()
                q_to = target_P[0].copy()
                q_t0 = t_k
                q_span = rng.uniform(0.15, 0.25)
                nxt = t_k + q_span
                n_corr += 1
        seg_t0, seg_t1 = t_k, nxt
        seg_q0 = q_eval(t_k)
        u = q_eval(nxt) - seg_q0
        seg_noise = sp["sd_const"] * rng.standard_normal(3)  # 1 mm floor per re-planned command
        seg_x0 = x_now_true.copy()
        seg_c0 = c_now.copy()

    pos_sd_mult = sp["pos_sd_mult"]
    p_rec = 1.0 / sp["gap"]
    n_used = n_max
    t_stop = None
    acc = np.zeros(3)
    prev_dq = np.zeros(3)
    for i in range(n_max):
        t = times[i]
        if i == 0:
            replan(0, 0.0, x0, x0)
        while t >= seg_t1:
            # close the running segment at its end time and re-plan exactly there
            xe = seg_x0 + (q_eval(seg_t1) - seg_q0) + seg_noise + acc
            ce = seg_c0 + (q_eval(seg_t1) - seg_q0)
            replan(i, seg_t1, xe, ce)
            acc = np.zeros(3)
            prev_dq = np.zeros(3)
        prog = float(mj((t - seg_t0) / (seg_t1 - seg_t0)))
        dq = q_eval(t) - seg_q0
        # signal-dependent noise on each frame's command increment u: 0.1 |u| eps1
        acc = acc + sp["sd_gain"] * np.linalg.norm(dq - prev_dq) * rng.standard_normal(3)
        prev_dq = dq
        x_true[i] = seg_x0 + dq + seg_noise * prog + acc
        x_cmd[i] = seg_c0 + dq
        # sensor
        s_nf = w2s(x_true[i])
        h_mm = s_nf[1] * 1000.0
        sig = 0.0005 * (1 + max(0.0, h_mm - 250.0) / 100.0) * pos_sd_mult
        if i > 0:
            if lost:
                lost = rng.uniform() >= p_rec
            else:
                lost = rng.uniform() < sp["p_loss"]
        Ro = orient(t)
        read_sensor(rng, sp, i, lost, s_nf, sig, Ro, x_true, times, tracked, rep_s, rep_v, rep_n, rep_d)
        eff[i] = s2w(rep_s[i])
        effn[i] = dir_s2w(rep_n[i])
        if contact is None:
            if palm_in_contact(objects[obj], gtype, eff[i] + D_PALM * effn[i]):
                contact = i
                t_stop = t + rng.uniform(0.2, 0.5)
            elif n_corr > 4 or t > T_end + 3.0:
                # force contact at the closest sample so far
                dist = np.linalg.norm(eff[:i + 1] + D_PALM * effn[:i + 1] - tg_final["c"], axis=1)
                contact = int(np.argmin(dist))
                t_stop = times[contact] + rng.uniform(0.2, 0.5)
        if t_stop is not None and i + 1 < n_max and times[i + 1] > t_stop:
            n_used = i + 1
            break
    if contact is None:
        raise RuntimeError("episode ran out of samples without contact")
    return finish_episode(rng, objects, obj, gtype, plan, times, n_used, contact, tracked, rep_s, rep_v, rep_n,
                          rep_d, eff, effn, n_corr)


def finish_episode(rng, objects, obj, gtype, plan, times, n_used, contact, tracked, rep_s, rep_v, rep_n,
                   rep_d, eff, effn, n_corr):
    """Grab strength, yaw and the contact labels of a simulated episode, cut to its n_used samples."""
    T_end, init_obj, switch, t_sw, hes = plan.T_end, plan.init_obj, plan.switch, plan.t_sw, plan.hes
    sl = slice(0, n_used)
    times = times[sl]
    # grab
    t_c = times[contact]
    g0 = min(0.75 * T_end, t_c - 0.1)
    g = mj((times - g0) / max(t_c - g0, 1e-3))
    g = np.clip(g + rng.normal(0, 0.02, len(times)), 0, 1).astype(np.float64)
    g[contact:] = np.clip(1.0 - np.abs(rng.normal(0, 0.01, n_used - contact)), 0, 1)
    # tracked rows repeat grab too
    tr = tracked[sl]
    for i in range(1, n_used):
        if tr[i] == 0:
            g[i] = g[i - 1]
    rn = rep_n[sl] / np.linalg.norm(rep_n[sl], axis=1, keepdims=True)
    rd = rep_d[sl] / np.linalg.norm(rep_d[sl], axis=1, keepdims=True)
    yaw_s = np.arctan2(rd[:, 0], -rd[:, 2])
    dw = dir_s2w(rd)
    eff_yaw = np.arctan2(dw[:, 0], dw[:, 1])
    # labels
    cp = eff[contact] + D_PALM * effn[contact]
    ox, oy, zb, r, hh = objects[obj]
    rel = np.array([cp[0] - ox, cp[1] - oy])
    if gtype == 0:
        nr = np.linalg.norm(rel)
        if nr > r:
            rel *= r / nr
        cpt = np.array([ox + rel[0], oy + rel[1], zb + hh])
    else:
        rel = rel / max(np.linalg.norm(rel), 1e-9) * r
        cpt = np.array([ox + rel[0], oy + rel[1], np.clip(cp[2], zb, zb + hh)])
    pn = effn[contact] / np.linalg.norm(effn[contact])
    return dict(time=times, pos=rep_s[sl], vel=rep_v[sl], nrm=rn, dirn=rd, yaw=yaw_s, grab=g,
                tracked=tr, eff=eff[sl], eff_yaw=eff_yaw, contact=contact, cpt=cpt, pn=pn,
                start=eff[0], init_obj=init_obj,
                switch_step=int(np.searchsorted(times, t_sw)) if switch else -1,
                n_corr=n_corr, hes=hes)


# ---------------------------------------------------------------- file writing
def write_file(args):
    t0 = time.time()
    style_names = ["brief", "older", "noisy_tracking", "curved"]
    ops = []
    for j in range(N_OPERATORS):
        orng = np.random.default_rng(np.random.SeedSequence([args.seed, 2, j]))
        ops.append(float(orng.lognormal(0.0, 0.25)))
    tmp = args.out + ".tmp%d" % os.getpid()
    hits_obj, hits_mask, total = 0, 0, 0
    stats = dict(corr=0, hes=0, switch=0, dropout_frames=0, frames=0)
    with h5py.File(tmp, "w", track_order=False) as f:
        f.attrs["schema"] = "teleintent.episodes"
        f.attrs["schema_version"] = np.int64(1)
        f.attrs["schema_minor"] = np.int64(0)
        f.attrs["scenario"] = "grasp"
        f.attrs["rate_hz"] = np.float64(RATE_HZ)
        f.attrs["generator"] = "indep sim_grasp.py 1.0 (style=%s, seed=%d)" % (args.style, args.seed)
        eg = f.create_group("episodes")
        for sc in range(args.scenes):
            srng = np.random.default_rng(np.random.SeedSequence([args.seed, 1, sc]))
            scene = sample_scene(srng)
            static = render_static(scene)
            mask, cell_obj = static_mask(static[2], 4)
            rend = FrameRenderer(static)
            for obj in range(4):
                for gtype in range(2):
                    e = 8 * sc + 2 * obj + gtype
                    rng = np.random.default_rng(np.random.SeedSequence([args.seed, 0, e]))
                    style = args.style if args.style != "mixed" else style_names[int(rng.integers(4))]
                    sp = style_params(style)
                    op = int(rng.integers(N_OPERATORS))
                    ep = simulate_episode(rng, scene, obj, gtype, sp, ops[op])
                    T = len(ep["time"])
                    depth = np.zeros((T, OUT, OUT), np.uint16)
                    for i in range(T):
                        depth[i] = rend.render(rng, ep["eff"][i])
                    g = eg.create_group("ep_%06d" % e)
                    kw = dict(track_times=False)
                    g.create_dataset("time", data=ep["time"].astype(np.float64), **kw)
                    g.create_dataset("hand/position", data=ep["pos"].astype(np.float32), **kw)
                    g.create_dataset("hand/velocity", data=ep["vel"].astype(np.float32), **kw)
                    g.create_dataset("hand/palm_normal", data=ep["nrm"].astype(np.float32), **kw)
                    g.create_dataset("hand/direction", data=ep["dirn"].astype(np.float32), **kw)
                    g.create_dataset("hand/yaw", data=ep["yaw"].astype(np.float32), **kw)
                    g.create_dataset("hand/grab", data=ep["grab"].astype(np.float32), **kw)
                    g.create_dataset("hand/tracked", data=ep["tracked"].astype(np.uint8), **kw)
                    g.create_dataset("effector/position", data=ep["eff"].astype(np.float32), **kw)
                    g.create_dataset("effector/yaw", data=ep["eff_yaw"].astype(np.float32), **kw)
                    g.create_dataset("scene/objects", data=scene.astype(np.float32), **kw)
                    g.create_dataset("scene/obstacles", data=np.zeros((0, 5), np.float32), **kw)
                    g.create_dataset("scene/start", data=ep["start"].astype(np.float32), **kw)
                    g.create_dataset("scene/goal", data=GOAL, **kw)
                    g.create_dataset("depth", data=depth, chunks=(1, OUT, OUT), compression="gzip",
                                     compression_opts=4, **kw)
                    g.create_dataset("mask", data=np.broadcast_to(mask, (T, OUT, OUT)).copy(),
                                     chunks=(1, OUT, OUT), compression="gzip", compression_opts=4, **kw)
                    g.create_dataset("camera/K", data=K_STORED.astype(np.float32), **kw)
                    g.create_dataset("camera/T_world_cam", data=T_WORLD_CAM.astype(np.float32), **kw)
                    g.create_dataset("label/contact_point", data=ep["cpt"].astype(np.float32), **kw)
                    uv = project_stored(ep["cpt"])
                    g.create_dataset("label/contact_pixel", data=uv.astype(np.float32), **kw)
                    g.create_dataset("label/palm_normal", data=ep["pn"].astype(np.float32), **kw)
                    g.create_dataset("label/segment", data=np.int64(2 * obj + gtype), **kw)
                    g.create_dataset("label/contact_step", data=np.int64(ep["contact"]), **kw)
                    g.attrs["num_samples"] = np.int64(T)
                    g.attrs["target"] = np.int64(obj)
                    g.attrs["group"] = "o%d_%s" % (obj, "top" if gtype == 0 else "side")
                    g.attrs["grasp_type"] = "top" if gtype == 0 else "side"
                    g.attrs["initial_target"] = np.int64(ep["init_obj"])
                    g.attrs["switch_step"] = np.int64(ep["switch_step"])
                    g.attrs["operator_style"] = style
                    g.attrs["operator"] = np.int64(op)
                    g.attrs["scene_index"] = np.int64(sc)
                    g.attrs["complete"] = np.int64(1)
                    # label sanity: stored pixel on the target's mask at contact_step
                    ui, vi = int(round(float(uv[0]))), int(round(float(uv[1])))
                    total += 1
                    if 0 <= ui < OUT and 0 <= vi < OUT:
                        hits_mask += int(mask[vi, ui] == 1)
                        hits_obj += int(cell_obj[vi, ui] == obj)
                    stats["corr"] += int(ep["n_corr"] > 0)
                    stats["hes"] += int(ep["hes"])
                    stats["switch"] += int(ep["switch_step"] >= 0)
                    stats["dropout_frames"] += int((ep["tracked"] == 0).sum())
                    stats["frames"] += T
            print("scene %d done, %.1f s" % (sc, time.time() - t0), flush=True)
    os.replace(tmp, args.out)
    print("wrote %s: %d episodes, %d frames, %.1f s" % (args.out, total, stats["frames"], time.time() - t0))
    print("label check: contact pixel on mask %d/%d = %.3f; on the TARGET object's cells %d/%d = %.3f"
          % (hits_mask, total, hits_mask / total, hits_obj, total, hits_obj / total))
    print("episodes with corrective submovement %d, hesitation %d, goal switch %d; dropout frames %.4f"
          % (stats["corr"], stats["hes"], stats["switch"], stats["dropout_frames"] / stats["frames"]))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", required=True)
    ap.add_argument("--scenes", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--style", default="brief", choices=list(STYLES) + ["mixed"])
    # diagnostics (docs/transfer.md): which of this simulator's choices a model trips on
    ap.add_argument("--camera-position", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="camera position in the world (m), default %s" % CAM_POS.tolist())
    ap.add_argument("--camera-look-at", type=float, nargs=3, metavar=("X", "Y", "Z"),
                    help="point on the optical axis (m), default %s" % CAM_LOOK.tolist())
    ap.add_argument("--gain", type=float, help="sensor-to-world motion gain, default %g" % GAIN)
    args = ap.parse_args()
    set_diagnostic_overrides(args)
    write_file(args)


def bad_argument(text):
    print("grasp.py: " + text, file=sys.stderr)
    sys.exit(2)


def set_diagnostic_overrides(args):
    """Replaces the module's camera pose and gain before anything is generated."""
    global CAM_POS, CAM_LOOK, RWC, T_WORLD_CAM, GAIN
    if args.gain is not None:
        if not (0.1 <= args.gain <= 10.0):
            bad_argument("--gain: expected 0.1-10, got %g" % args.gain)
        GAIN = args.gain
    if args.camera_position is not None:
        CAM_POS = np.array(args.camera_position, float)
    if args.camera_look_at is not None:
        CAM_LOOK = np.array(args.camera_look_at, float)
    if np.linalg.norm(CAM_LOOK - CAM_POS) < 0.1:
        bad_argument("--camera-look-at: expected a point at least 0.1 m from the camera")
    RWC, T_WORLD_CAM = camera_pose()


if __name__ == "__main__":
    main()
