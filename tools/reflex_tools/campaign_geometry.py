"""Where a contact scenario's obstacle touches the robot, and how to move it along the contacted
body (docs/campaigns.md, "Contact position").

The simulator's contact model (services/bridge/sim.cpp `Sim::contacts`) is planar: the platform is a
disc of radius platform_radius_m about the platform origin p, link 1 of chain i a capsule from the
base A_i to the passive joint B_i, link 2 a capsule from B_i to the platform joint C_i; the obstacle
a cylinder. A p2p scenario moves the platform on the straight line between its two waypoints
(x, y and phi interpolated together, P2PMove). So the first touch along the path follows from the
inverse kinematics of the scenario's true robot alone (model.cpp: C_i = p + R(phi) c_i, the elbow
from the triangle A_i B_i C_i), without running the simulator:

- links: the contact point is the closest point of the link's segment, at fraction s in [0, 1]
  from its proximal joint (A_i for link 1, B_i for link 2). To move it to s', the obstacle is
  translated along the link's direction at the pose of first touch by (s' - s) L; the link then
  still touches it at that pose (the distance to the link's line is unchanged), and the first
  touch along the path is searched again and the step repeated until |s - s'| < 0.01.
- platform: the contact point is on the disc's rim; its position p in [0, 1] is the sideways
  offset of the obstacle from the platform's straight path, (2p - 1)(r_obstacle + r_platform):
  0.5 = head-on, 0 / 1 = grazing on the right / left of the direction of motion. The obstacle
  is moved perpendicular to the path, keeping its distance along the path.

The time of first touch (P2PMove's profile at the scenario's approach speed) gives the run's
duration: start dwell + time to contact + a tail for the reaction and the stop.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import yaml

from .paths import REPO

PLATFORM_RADIUS_M = 0.13   # services/bridge/scenario.h BodyGeometryConfig defaults
LINK1_RADIUS_M = 0.025
LINK2_RADIUS_M = 0.02
MAX_SPEED_MPS = 1.0        # TrajectoryConfig defaults (scenario.h), used when a file names none
MAX_ACCEL_MPS2 = 5.0
MAX_RATE_DPS = 60.0
MAX_ANGACC_DPS2 = 600.0
# After the predicted first touch a contact run needs time to show the reaction: detection within
# tens of ms, the stop ~0.3 s (measured), then rest. TAIL_S is what `reflex scenario run` adds when
# it derives a duration (the campaign's contact.tail_s default); MIN_TAIL_S the least it accepts
# from an explicit duration_s (the campaign's smallest tail_s), below which the run would end
# before the contact is detected.
TAIL_S = 0.6
MIN_TAIL_S = 0.1


class GeometryError(ValueError):
    """The contact geometry cannot be derived (no contact along the path, unreachable pose...)."""


class Unreachable(GeometryError):
    """The move leaves the workspace: the bridge refuses such a trajectory itself, with its reason."""


def set_dotted(doc: dict, key: str, value):
    d = doc
    parts = key.split(".")
    for p in parts[:-1]:
        if not isinstance(d.get(p), dict):
            d[p] = {}
        d = d[p]
    d[parts[-1]] = value


def get_dotted(doc: dict, key: str, default=None):
    d = doc
    for p in key.split("."):
        if not isinstance(d, dict) or p not in d:
            return default
        d = d[p]
    return d


def apply_sets(doc: dict, sets) -> dict:
    """The scenario document with `key=value` overrides applied (values parsed as YAML, as the
    bridge's --set does)."""
    import copy

    out = copy.deepcopy(doc)
    for s in sets:
        k, _, v = s.partition("=")
        set_dotted(out, k.strip(), yaml.safe_load(v))
    return out


@dataclass
class Chain:
    A: np.ndarray
    l1: float
    l2: float
    elbow: int
    c_E: np.ndarray   # platform joint in E


def load_robot(path) -> tuple[list[Chain], dict]:
    return _load_robot(str(path))


@lru_cache(maxsize=16)
def _load_robot(path: str):
    p = Path(path)
    if not p.is_absolute():
        p = REPO / p
    doc = yaml.safe_load(p.read_text())
    pl = doc["platform"]
    chains = []
    for ch, ang in zip(doc["chains"], pl["joint_angles_deg"]):
        a = math.radians(ang)
        chains.append(Chain(np.array(ch["base_m"], float), float(ch["l1_m"]), float(ch["l2_m"]),
                            int(ch.get("elbow", 1)),
                            pl["joint_radius_m"] * np.array([math.cos(a), math.sin(a)])))
    return chains, doc


def rot(phi, v):
    c, s = math.cos(phi), math.sin(phi)
    return np.array([c * v[0] - s * v[1], s * v[0] + c * v[1]])


def bodies_at(chains, x) -> dict:
    """Segments (P0, P1) of every link and the platform centre at pose x = (x m, y m, phi rad);
    None where the pose is out of reach."""
    p = np.array(x[:2], float)
    out = {"platform": (p, p)}
    for i, ch in enumerate(chains):
        C = p + rot(x[2], ch.c_E)
        d = C - ch.A
        D = float(np.linalg.norm(d))
        if not (abs(ch.l1 - ch.l2) < D < ch.l1 + ch.l2):
            return None
        cg = (ch.l1 ** 2 + D ** 2 - ch.l2 ** 2) / (2 * ch.l1 * D)
        alpha = math.atan2(d[1], d[0]) - ch.elbow * math.acos(max(-1.0, min(1.0, cg)))
        B = ch.A + ch.l1 * np.array([math.cos(alpha), math.sin(alpha)])
        out[f"chain{i + 1}_link1"] = (ch.A, B)
        out[f"chain{i + 1}_link2"] = (B, C)
    return out


def closest(P0, P1, o):
    d = P1 - P0
    L2 = float(d @ d)
    t = 0.0 if L2 < 1e-24 else min(1.0, max(0.0, float((o - P0) @ d) / L2))
    return t, float(np.linalg.norm(P0 + t * d - o))


def radii(doc) -> dict:
    g = get_dotted(doc, "sim.geometry", {}) or {}
    return {"platform": float(g.get("platform_radius_m", PLATFORM_RADIUS_M)),
            "link1": float(g.get("link1_radius_m", LINK1_RADIUS_M)),
            "link2": float(g.get("link2_radius_m", LINK2_RADIUS_M))}


@dataclass
class Touch:
    body: str          # truth name: platform | chain<i>_link<j>
    position: float    # fraction along the link from its proximal joint, or the platform's sideways offset
    path_s: float      # fraction of the p2p move at first touch
    t_s: float         # [s] sample time of first touch (start dwell + move profile)
    pose: np.ndarray   # platform pose at first touch


def waypoints(doc):
    tr = doc.get("trajectory") or {}
    if tr.get("type") != "p2p":
        raise GeometryError(f"trajectory.type {tr.get('type')!r}: the contact position is derived for p2p moves only")
    w = [float(v) for v in tr.get("waypoints", [])]
    if len(w) != 6:
        raise GeometryError(f"trajectory.waypoints: expected one p2p move (2 points, 6 numbers), got {len(w)} numbers")
    x0 = np.array([w[0], w[1], math.radians(w[2])])
    x1 = np.array([w[3], w[4], math.radians(w[5])])
    return x0, x1


def move_time(doc, x0, x1, s: float) -> float:
    """[s] time after the start dwell at which P2PMove (trajectory.cpp) reaches fraction s."""
    tr = doc.get("trajectory") or {}
    vmax = float(tr.get("max_speed_mps", MAX_SPEED_MPS))
    if float(doc.get("approach_speed_mps", 0) or 0) > 0:
        vmax = float(doc["approach_speed_mps"])
    amax = float(tr.get("max_accel_mps2", MAX_ACCEL_MPS2))
    rate = math.radians(float(tr.get("max_rate_dps", MAX_RATE_DPS)))
    angacc = math.radians(float(tr.get("max_angacc_dps2", MAX_ANGACC_DPS2)))
    d = x1 - x0
    L, ang = float(np.hypot(d[0], d[1])), abs(float(d[2]))
    V = A = math.inf
    if L > 1e-12:
        V, A = min(V, vmax / L), min(A, amax / L)
    if ang > 1e-12:
        V, A = min(V, rate / ang), min(A, angacc / ang)
    if not math.isfinite(V):
        return 0.0
    if 2 * V * V / A > 1:
        V = math.sqrt(A / 2)
    Ta = 2 * V / A
    Tc = max(0.0, (1 - 2 * V * V / A) / V)
    T = 2 * Ta + Tc

    def prof(t):
        if t <= 0:
            return 0.0
        if t >= T:
            return 1.0
        w = 2 * math.pi / Ta

        def ramp(tau):
            return A * (0.25 * tau * tau + (math.cos(w * tau) - 1) / (2 * w * w))
        if t < Ta:
            return ramp(t)
        if t < Ta + Tc:
            return V * V / A + V * (t - Ta)
        return 1 - ramp(T - t)

    lo, hi = 0.0, T
    for _ in range(60):   # the profile is monotonic: bisection
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if prof(mid) < s else (lo, mid)
    return hi


def _first_hit_step(chains, x0, x1, o, r_ob, rad, n):
    """The first of the n + 1 path steps at which any body touches the obstacle (vectorised
    bodies_at / closest over the steps); None if none does."""
    s = np.linspace(0.0, 1.0, n + 1)
    x = x0[None, :] + s[:, None] * (x1 - x0)[None, :]
    p = x[:, :2]
    c, sn = np.cos(x[:, 2]), np.sin(x[:, 2])

    def seg_dist(P0, P1):
        d = P1 - P0
        L2 = np.maximum(np.sum(d * d, axis=1), 1e-24)
        t = np.clip(np.sum((o - P0) * d, axis=1) / L2, 0.0, 1.0)
        return np.linalg.norm(P0 + t[:, None] * d - o, axis=1)

    touch = np.linalg.norm(p - o, axis=1) < r_ob + rad["platform"]
    for ch in chains:
        C = p + np.stack([c * ch.c_E[0] - sn * ch.c_E[1], sn * ch.c_E[0] + c * ch.c_E[1]], axis=1)
        d = C - ch.A
        D = np.linalg.norm(d, axis=1)
        cg = np.clip((ch.l1 ** 2 + D ** 2 - ch.l2 ** 2) / (2 * ch.l1 * D), -1.0, 1.0)
        alpha = np.arctan2(d[:, 1], d[:, 0]) - ch.elbow * np.arccos(cg)
        B = ch.A + ch.l1 * np.stack([np.cos(alpha), np.sin(alpha)], axis=1)
        A = np.broadcast_to(ch.A, B.shape)
        touch |= seg_dist(A, B) < r_ob + rad["link1"]
        touch |= seg_dist(B, C) < r_ob + rad["link2"]
        reach = (D > abs(ch.l1 - ch.l2)) & (D < ch.l1 + ch.l2)
        if not reach.all():
            bad = int(np.argmin(reach))
            if not touch[:bad + 1].any():
                raise Unreachable(f"the move leaves the reachable workspace at {100 * s[bad]:.0f} % of the path")
    idx = np.nonzero(touch)[0]
    return int(idx[0]) if len(idx) else None


def first_touch(doc, obstacle_xy=None, n=400) -> Touch:
    """First body the obstacle touches along the scenario's p2p move (doc: the scenario with its
    overrides applied): a scan in n steps, then bisection of the first step that touches."""
    chains, _ = load_robot(doc.get("robot", "config/robots/imes_bench_sim.yaml"))
    ob = doc.get("obstacle") or {}
    o = np.array(obstacle_xy if obstacle_xy is not None else ob.get("position_m"), float)
    r_ob = float(ob.get("radius_m", 0.05))
    rad = radii(doc)
    x0, x1 = waypoints(doc)

    def hit(s):
        x = x0 + s * (x1 - x0)
        segs = bodies_at(chains, x)
        if segs is None:
            raise Unreachable(f"the move leaves the reachable workspace at {100 * s:.0f} % of the path")
        hits = []
        for name, (P0, P1) in segs.items():
            r_b = rad["platform" if name == "platform" else name[-5:]]
            t, dist = closest(P0, P1, o)
            if dist < r_ob + r_b:
                hits.append((dist - r_ob - r_b, name, t))
        return x, (min(hits) if hits else None)

    k = _first_hit_step(chains, x0, x1, o, r_ob, rad, n)
    if k is not None:
        lo, hi = (k - 1) / n, k / n
        if k == 0:
            raise GeometryError("the obstacle touches the robot at the start pose")
        for _ in range(20):
            mid = 0.5 * (lo + hi)
            lo, hi = (lo, mid) if hit(mid)[1] is not None else (mid, hi)
        x, (_, name, t) = hit(hi)
        if name == "platform":
            d = (x1 - x0)[:2]
            u = d / np.linalg.norm(d)
            nrm = np.array([-u[1], u[0]])
            pos = 0.5 * (1.0 + float((o - x[:2]) @ nrm) / (r_ob + rad["platform"]))
        else:
            pos = t
        t_s = float((doc.get("trajectory") or {}).get("start_dwell_s", 0.0)) + move_time(doc, x0, x1, hi)
        return Touch(name, pos, hi, t_s, x)
    raise GeometryError("the obstacle is never touched along the move")


def place_obstacle(doc, position: float, tol=0.01, iterations=8) -> tuple[np.ndarray, Touch]:
    """The obstacle position that puts the first touch at `position` on the body the scenario's
    own obstacle touches first (see the module's docstring); GeometryError if it cannot."""
    ref = first_touch(doc)
    ob = doc.get("obstacle") or {}
    o = np.array(ob.get("position_m"), float)
    chains, _ = load_robot(doc.get("robot", "config/robots/imes_bench_sim.yaml"))
    rad = radii(doc)
    if ref.body == "platform":
        if not 0.025 <= position <= 0.975:
            raise GeometryError(f"contact_position {position:g} on the platform: expected a rim position in [0.025, 0.975]")
        x0, x1 = waypoints(doc)
        d = (x1 - x0)[:2]
        u = d / np.linalg.norm(d)
        nrm = np.array([-u[1], u[0]])
        along = float((o - x0[:2]) @ u)
        new = x0[:2] + along * u + (2 * position - 1) * (float(ob.get("radius_m", 0.05)) + rad["platform"]) * nrm
        t = first_touch(doc, new)
        if t.body != "platform":
            raise GeometryError(f"contact_position {position:g}: {t.body} is touched before the platform")
        return new, t
    if not 0.0 <= position <= 1.0:
        raise GeometryError(f"contact_position {position:g} on {ref.body}: expected a fraction in [0, 1]")
    cur = ref
    for _ in range(iterations):
        if abs(cur.position - position) < tol and cur.body == ref.body:
            return o, cur
        P0, P1 = bodies_at(chains, cur.pose)[ref.body]
        o = o + (position - cur.position) * (P1 - P0)
        cur = first_touch(doc, o)
        if cur.body != ref.body:
            raise GeometryError(f"contact_position {position:g} on {ref.body}: {cur.body} is touched first")
    if abs(cur.position - position) < tol:
        return o, cur
    raise GeometryError(f"contact_position {position:g} on {ref.body}: reached {cur.position:.3f} only")


def move_end_s(doc) -> float:
    """[s] sample time at which the scenario's p2p move ends (start dwell + the whole profile)."""
    x0, x1 = waypoints(doc)
    return float((doc.get("trajectory") or {}).get("start_dwell_s", 0.0)) + move_time(doc, x0, x1, 1.0)
