"""The campaign spec (docs/campaigns.md): reading, validation and its expansion into runs.

Every error names the spec file, the key, what was expected and what was found; nothing is run
before the whole spec (and the geometry of every contact run) has been checked."""
from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from . import campaign_geometry as geo
from .paths import REPO

CONTACT_SCENARIOS = ("platform_collision", "link1_collision", "link2_collision", "chain_clamping")
FREE_SCENARIO = "contact_free_rectangle"
SAMPLINGS = ("grid", "random", "lhs")
TRANSPORTS = ("auto", "inproc", "udpm")
TOP_KEYS = {"name", "description", "mode", "transport", "methods", "contact", "contact_free",
            "thresholds", "tradeoff_factors", "timeout_s"}
CONTACT_KEYS = {"scenarios", "sampling", "parameters", "scenario_parameters", "sets", "tail_s"}
FREE_KEYS = {"scenario", "seeds", "duration_s", "sets"}
SAMPLING_KEYS = {"kind", "n", "seed"}
THRESHOLD_KEYS = {"source", "factor"}
# Parameters a campaign may vary, with the allowed range of their values (None: not numeric).
# Other scenario keys under these prefixes pass through to the bridge, which checks them itself.
PARAMS = {
    "seed": (0, 2 ** 31 - 1),
    "approach_speed_mps": (0.01, 3.0),            # bridge: [0, 3]; the issue asks for 0.1-0.8
    "contact_position": (0.0, 1.0),               # along the contacted body (campaign_geometry)
    "obstacle.stiffness_N_per_m": (1.0, 1e8),
    "obstacle.damping_Ns_per_m": (0.0, 1e5),
    "obstacle.radius_m": (0.001, 0.5),
    "obstacle.contact_law": None,
    "obstacle.hc_exponent": (1.0, 3.0),
    "sim.imu.position_m": None,
    "sim.imu.euler_xyz_deg": None,
    "sim.profile": None,
    "estimator_config": None,
    "detector_config": None,
}
PASS_PREFIXES = ("sim.", "obstacle.", "trajectory.", "reaction.", "controller.")
CHOICES = {"obstacle.contact_law": ("kelvin_voigt", "hunt_crossley"), "sim.profile": ("ideal", "bench")}
FILE_PARAMS = ("estimator_config", "detector_config")
DEFAULT_TAIL_S = 0.6     # [s] after the first touch: reaction, stop (~0.3 s measured) and rest
DEFAULT_FACTORS = [0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 3.0]


class SpecError(ValueError):
    pass


def scenario_dir() -> Path:
    return Path(os.environ.get("REFLEX_SCENARIO_DIR", REPO / "config" / "scenarios"))


@dataclass
class Spec:
    path: Path
    doc: dict
    name: str
    mode: str
    transport: str
    methods: list
    scenarios: list
    sampling: dict
    parameters: dict          # name -> {"values": [...]} | {"range": [lo, hi], "steps": n}
    per_scenario: dict        # scenario -> parameters replacing (or adding to) `parameters` there
    sets: list
    tail_s: float
    free: dict | None         # {"scenario", "seeds": [...], "duration_s", "sets"}
    thresholds: dict          # {"source": "config" | "contact_free", "factor": f}
    factors: list
    timeout_s: float | None
    hash: str = ""
    runs: list = field(default_factory=list)


def _err(path, key, expected, got):
    return SpecError(f"{path}: {key}: expected {expected}, got {got!r}")


def _num(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def spec_hash(doc: dict) -> str:
    """Hash of the parsed spec (comments and layout do not count) and of the contents of the
    scenario and config files it names, so a changed scenario or estimator file is a different
    campaign."""
    h = hashlib.sha256(json.dumps(doc, sort_keys=True, default=str).encode())
    names = list((doc.get("contact") or {}).get("scenarios") or [])
    if isinstance(doc.get("contact_free"), dict):
        names.append(doc["contact_free"].get("scenario", FREE_SCENARIO))
    for n in names:
        f = scenario_dir() / f"{n}.yaml"
        if isinstance(n, str) and f.is_file():
            h.update(f.read_bytes())
    params = ((doc.get("contact") or {}).get("parameters") or {})
    for k in FILE_PARAMS:
        spec = params.get(k)
        vals = spec if isinstance(spec, list) else (spec or {}).get("values", []) if isinstance(spec, dict) else []
        for v in vals:
            p = resolve_file(v)
            if p.is_file():
                h.update(p.read_bytes())
    return h.hexdigest()[:16]


def resolve_file(v) -> Path:
    p = Path(str(v))
    return p if p.is_absolute() else (REPO / p)


def _check_param(path, name, spec):
    key = f"contact.parameters.{name}"
    if name not in PARAMS and not name.startswith(PASS_PREFIXES):
        raise _err(path, key, "one of " + ", ".join(PARAMS) + " (or a scenario key under "
                   + ", ".join(PASS_PREFIXES) + ")", name)
    if isinstance(spec, list):
        spec = {"values": spec}
    if not isinstance(spec, dict) or not ({"values", "range"} & set(spec)):
        raise _err(path, key, "a list of values or {range: [lo, hi], steps: N}", spec)
    bad = set(spec) - {"values", "range", "steps"}
    if bad:
        raise _err(path, f"{key}.{sorted(bad)[0]}", "values, range or steps", sorted(bad)[0])
    lim = PARAMS.get(name)
    if "range" in spec:
        r = spec["range"]
        if not (isinstance(r, list) and len(r) == 2 and all(_num(v) for v in r)):
            raise _err(path, f"{key}.range", "[lo, hi], two numbers", r)
        if r[0] > r[1]:
            raise _err(path, f"{key}.range", "lo <= hi", r)
        if lim is not None and (r[0] < lim[0] or r[1] > lim[1]):
            raise _err(path, f"{key}.range", f"within [{lim[0]:g}, {lim[1]:g}]", r)
        if name in CHOICES or name in FILE_PARAMS or name in ("sim.imu.position_m", "sim.imu.euler_xyz_deg"):
            raise _err(path, f"{key}.range", "a list of values (this parameter is not a number)", r)
        if "steps" in spec and not (isinstance(spec["steps"], int) and spec["steps"] >= 1):
            raise _err(path, f"{key}.steps", "an integer >= 1", spec["steps"])
        return {"range": [float(r[0]), float(r[1])], **({"steps": spec["steps"]} if "steps" in spec else {})}
    vals = spec["values"]
    if not isinstance(vals, list) or not vals:
        raise _err(path, f"{key}.values", "a non-empty list", vals)
    for i, v in enumerate(vals):
        where = f"{key}[{i}]"
        if lim is not None and not (_num(v) and lim[0] <= v <= lim[1]):
            raise _err(path, where, f"a number in [{lim[0]:g}, {lim[1]:g}]", v)
        if name in CHOICES and v not in CHOICES[name]:
            raise _err(path, where, " | ".join(CHOICES[name]), v)
        if name in ("sim.imu.position_m", "sim.imu.euler_xyz_deg") and not (
                isinstance(v, list) and len(v) == 3 and all(_num(x) for x in v)):
            raise _err(path, where, "[x, y, z], three numbers", v)
        if name == "sim.imu.euler_xyz_deg" and any(abs(x) > 90 for x in v):
            raise _err(path, where, "angles in [-90, 90] deg", v)
        if name == "sim.imu.position_m" and math.hypot(*v) > 1.0:
            raise _err(path, where, "|p| <= 1 m", v)
        if name in FILE_PARAMS and not resolve_file(v).is_file():
            raise _err(path, where, "an existing file (relative to the repository)", v)
        if name == "seed" and not isinstance(v, int):
            raise _err(path, where, "an integer seed", v)
    return {"values": list(vals)}


def load_spec(path) -> Spec:
    path = Path(path)
    try:
        doc = yaml.safe_load(path.read_text())
    except OSError as e:
        raise SpecError(f"{path}: cannot read: {e.strerror}") from None
    except yaml.YAMLError as e:
        raise SpecError(f"{path}: not valid YAML: {e}") from None
    if not isinstance(doc, dict):
        raise _err(path, "(top level)", "a mapping", doc)
    for k in doc:
        if k not in TOP_KEYS:
            raise _err(path, k, "one of " + ", ".join(sorted(TOP_KEYS)), k)
    mode = doc.get("mode", "lockstep")
    if mode not in ("lockstep", "realtime"):
        raise _err(path, "mode", "lockstep | realtime", mode)
    transport = doc.get("transport", "auto")
    if transport not in TRANSPORTS:
        raise _err(path, "transport", " | ".join(TRANSPORTS), transport)
    from .methods import ORACLE, methods as all_methods

    known = all_methods() + [ORACLE]
    methods = doc.get("methods", known)
    if not isinstance(methods, list) or not methods:
        raise _err(path, "methods", "a non-empty list of " + ", ".join(known), methods)
    for i, m in enumerate(methods):
        if m not in known:
            raise _err(path, f"methods[{i}]", "one of " + ", ".join(known), m)
    c = doc.get("contact") or {}
    if not isinstance(c, dict):
        raise _err(path, "contact", "a mapping", c)
    for k in c:
        if k not in CONTACT_KEYS:
            raise _err(path, f"contact.{k}", "one of " + ", ".join(sorted(CONTACT_KEYS)), k)
    have = sorted(x.stem for x in scenario_dir().glob("*.yaml"))
    scen = c.get("scenarios", []) if c else []
    if c and (not isinstance(scen, list) or not scen):
        raise _err(path, "contact.scenarios", "a non-empty list of contact scenarios", scen)
    for i, n in enumerate(scen):
        if n not in have:
            raise _err(path, f"contact.scenarios[{i}]", "a scenario of " + str(scenario_dir()) + " (" + ", ".join(have) + ")", n)
        if n == FREE_SCENARIO:
            raise _err(path, f"contact.scenarios[{i}]", "a contact scenario (contact-free runs go under contact_free)", n)
    sampling = c.get("sampling", {"kind": "grid"})
    if not isinstance(sampling, dict):
        raise _err(path, "contact.sampling", "a mapping {kind, n, seed}", sampling)
    for k in sampling:
        if k not in SAMPLING_KEYS:
            raise _err(path, f"contact.sampling.{k}", "kind, n or seed", k)
    kind = sampling.get("kind", "grid")
    if kind not in SAMPLINGS:
        raise _err(path, "contact.sampling.kind", " | ".join(SAMPLINGS), kind)
    if kind != "grid" and not (isinstance(sampling.get("n"), int) and sampling["n"] >= 1):
        raise _err(path, "contact.sampling.n", f"an integer >= 1 (runs per scenario for {kind})", sampling.get("n"))
    if not isinstance(sampling.get("seed", 0), int):
        raise _err(path, "contact.sampling.seed", "an integer", sampling.get("seed"))
    params = c.get("parameters") or {}
    if not isinstance(params, dict):
        raise _err(path, "contact.parameters", "a mapping name -> values | {range, steps}", params)
    params = {n: _check_param(path, n, s) for n, s in params.items()}
    per = c.get("scenario_parameters") or {}
    if not isinstance(per, dict):
        raise _err(path, "contact.scenario_parameters", "a mapping scenario -> parameters", per)
    for sn, ps in per.items():
        if sn not in scen:
            raise _err(path, f"contact.scenario_parameters.{sn}", "one of contact.scenarios (" + ", ".join(scen) + ")", sn)
        if not isinstance(ps, dict):
            raise _err(path, f"contact.scenario_parameters.{sn}", "a mapping name -> values | {range, steps}", ps)
    per = {sn: {n: _check_param(path, n, s) for n, s in ps.items()} for sn, ps in per.items()}
    if kind == "grid":
        for where, group in [("contact.parameters", params)] + [(f"contact.scenario_parameters.{k}", v) for k, v in per.items()]:
            for n, s in group.items():
                if "range" in s and "steps" not in s:
                    raise _err(path, f"{where}.{n}.steps", "an integer >= 1 (a grid needs steps for a range)", None)
    sets = c.get("sets", [])
    if not isinstance(sets, list) or not all(isinstance(s, str) and "=" in s for s in sets):
        raise _err(path, "contact.sets", "a list of 'key=value' scenario overrides", sets)
    tail = c.get("tail_s", DEFAULT_TAIL_S)
    if not (_num(tail) and 0.1 <= tail <= 10):
        raise _err(path, "contact.tail_s", "a number of seconds in [0.1, 10]", tail)
    free = doc.get("contact_free")
    if free is not None:
        if not isinstance(free, dict):
            raise _err(path, "contact_free", "a mapping {scenario, seeds, duration_s, sets}", free)
        for k in free:
            if k not in FREE_KEYS:
                raise _err(path, f"contact_free.{k}", "one of " + ", ".join(sorted(FREE_KEYS)), k)
        fs = free.get("scenario", FREE_SCENARIO)
        if fs not in have:
            raise _err(path, "contact_free.scenario", "a scenario of " + str(scenario_dir()), fs)
        seeds = free.get("seeds")
        if isinstance(seeds, dict):
            if set(seeds) - {"first", "count"} or not all(isinstance(seeds.get(k), int) for k in ("first", "count")) \
                    or seeds["count"] < 1:
                raise _err(path, "contact_free.seeds", "{first: int, count: int >= 1} or a list of integers", seeds)
            seeds = list(range(seeds["first"], seeds["first"] + seeds["count"]))
        if not (isinstance(seeds, list) and seeds and all(isinstance(s, int) and not isinstance(s, bool) for s in seeds)):
            raise _err(path, "contact_free.seeds", "{first: int, count: int >= 1} or a list of integers", seeds)
        if len(set(seeds)) != len(seeds):
            raise _err(path, "contact_free.seeds", "distinct seeds", seeds)
        dur = free.get("duration_s")
        if dur is not None and not (_num(dur) and 1.0 <= dur <= 3600):
            raise _err(path, "contact_free.duration_s", "a number of seconds in [1, 3600]", dur)
        fsets = free.get("sets", [])
        if not isinstance(fsets, list) or not all(isinstance(s, str) and "=" in s for s in fsets):
            raise _err(path, "contact_free.sets", "a list of 'key=value' scenario overrides", fsets)
        free = {"scenario": fs, "seeds": seeds, "duration_s": dur, "sets": fsets}
    if not scen and not free:
        raise _err(path, "contact / contact_free", "at least one of them", None)
    thr = doc.get("thresholds", {"source": "config"})
    if not isinstance(thr, dict) or set(thr) - THRESHOLD_KEYS:
        raise _err(path, "thresholds", "{source: config | contact_free, factor: F}", thr)
    src = thr.get("source", "config")
    if src not in ("config", "contact_free"):
        raise _err(path, "thresholds.source", "config | contact_free", src)
    factor = thr.get("factor", 2.0)
    if not (_num(factor) and 0.1 <= factor <= 100):
        raise _err(path, "thresholds.factor", "a number in [0.1, 100]", factor)
    if src == "contact_free":
        if not free:
            raise _err(path, "thresholds.source", "contact_free runs (a contact_free section) to derive from", src)
        varied = [n for n in ("estimator_config", "detector_config", "sim.profile") if n in params
                  and len(params[n].get("values", [])) > 1]
        if varied:
            raise _err(path, "thresholds.source", "config when " + ", ".join(varied) +
                       " vary (one set of derived thresholds cannot serve several estimators or profiles)", src)
    factors = doc.get("tradeoff_factors", DEFAULT_FACTORS)
    if not (isinstance(factors, list) and factors and all(_num(f) and f > 0 for f in factors)):
        raise _err(path, "tradeoff_factors", "a non-empty list of positive threshold scales", factors)
    if 1.0 not in [float(f) for f in factors]:
        factors = sorted([float(f) for f in factors] + [1.0])
    timeout = doc.get("timeout_s")
    if timeout is not None and not (_num(timeout) and timeout > 0):
        raise _err(path, "timeout_s", "a positive number of seconds (wall time per run)", timeout)
    sp = Spec(path=path, doc=doc, name=str(doc.get("name", path.stem)), mode=mode, transport=transport,
              methods=list(methods), scenarios=list(scen), sampling={"kind": kind, "n": sampling.get("n"),
                                                                     "seed": sampling.get("seed", 0)},
              parameters=params, per_scenario=per, sets=list(sets), tail_s=float(tail), free=free,
              thresholds={"source": src, "factor": float(factor)}, factors=[float(f) for f in factors],
              timeout_s=timeout)
    sp.hash = spec_hash(doc)
    sp.runs = expand(sp)
    return sp


def _grid_values(s):
    if "values" in s:
        return s["values"]
    lo, hi = s["range"]
    n = s["steps"]
    return [lo] if n == 1 else [lo + (hi - lo) * i / (n - 1) for i in range(n)]


def _from_unit(s, u: float, name: str):
    """A value of parameter spec s for a uniform number u in [0, 1)."""
    if "values" in s:
        return s["values"][min(len(s["values"]) - 1, int(u * len(s["values"])))]
    lo, hi = s["range"]
    v = lo + (hi - lo) * u
    return int(round(v)) if name == "seed" else v


def samples(sp: Spec, scenario: str | None = None) -> list[dict]:
    """Parameter sets of one contact scenario, in a fixed order (the same spec gives the same runs)."""
    params = dict(sp.parameters, **sp.per_scenario.get(scenario, {}))
    names = sorted(params)
    kind = sp.sampling["kind"]
    if kind == "grid":
        grids = [_grid_values(params[n]) for n in names]
        return [dict(zip(names, combo)) for combo in itertools.product(*grids)] if names else [{}]
    n = sp.sampling["n"]
    # each scenario its own stream (the spec's seed + the scenario's place), reproducible
    seed = sp.sampling["seed"] + (sp.scenarios.index(scenario) if scenario in sp.scenarios else 0)
    if kind == "random":
        import numpy as np

        rng = np.random.default_rng(seed)
        u = rng.random((n, len(names)))
    else:
        from scipy.stats import qmc

        u = qmc.LatinHypercube(d=max(1, len(names)), seed=seed).random(n)
    return [{nm: _from_unit(params[nm], float(u[i, j]), nm) for j, nm in enumerate(names)} for i in range(n)]


def _fmt_val(v):
    if isinstance(v, float):
        return float(f"{v:.6g}")
    if isinstance(v, list):
        return [_fmt_val(x) for x in v]
    return v


def run_id(task: dict) -> str:
    key = {k: task[k] for k in ("kind", "scenario", "seed", "sets", "estimator_config", "detector_config")}
    return hashlib.sha256(json.dumps(key, sort_keys=True).encode()).hexdigest()[:10]


def expand(sp: Spec) -> list[dict]:
    """Every run of the campaign: contact-free runs first (thresholds may come from them), then the
    contact runs. Each task carries everything a worker needs; its id hashes what makes the run."""
    runs = []
    if sp.free:
        fsets = list(sp.free["sets"])
        if sp.free["duration_s"]:
            from .run_configs import free_sets

            fsets += free_sets(sp.free["duration_s"])
        for seed in sp.free["seeds"]:
            runs.append({"kind": "free", "scenario": sp.free["scenario"], "seed": seed, "sets": fsets,
                         "params": {"seed": seed}, "estimator_config": None, "detector_config": None})
    sdir = scenario_dir()
    for scen in sp.scenarios:
        base = yaml.safe_load((sdir / f"{scen}.yaml").read_text())
        for ps in samples(sp, scen):
            ps = {k: _fmt_val(v) for k, v in ps.items()}
            sets = list(sp.sets)
            seed = ps.get("seed", base.get("seed"))
            for k, v in sorted(ps.items()):
                if k in ("seed", "contact_position") or k in FILE_PARAMS:
                    continue
                sets.append(f"{k}={json.dumps(v)}")
            task = {"kind": "contact", "scenario": scen, "seed": seed, "params": ps,
                    "estimator_config": ps.get("estimator_config"), "detector_config": ps.get("detector_config")}
            doc = geo.apply_sets(base, sets)
            try:
                if "contact_position" in ps:
                    o, touch = geo.place_obstacle(doc, float(ps["contact_position"]))
                    sets.append("obstacle.position_m=[%.6f, %.6f]" % (o[0], o[1]))
                else:
                    touch = geo.first_touch(doc)
                task["expected_body"] = touch.body
                task["expected_touch_s"] = round(touch.t_s, 4)
                sets.append(f"duration_s={round(touch.t_s + sp.tail_s, 3):g}")
            except geo.Unreachable as e:
                # the bridge checks a trajectory against the workspace itself: the run goes to it,
                # with the scenario's duration, and fails there with the bridge's own reason
                task["geometry_note"] = f"{scen}: contact geometry: {e}"
            except (geo.GeometryError, KeyError, TypeError, ValueError) as e:
                # recorded as a failed run with this reason; the rest of the campaign goes on
                task["geometry_error"] = f"{scen}: contact geometry: {e}"
            task["sets"] = sets
            runs.append(task)
    # the same run sampled twice (list values under random or lhs sampling): run it once
    seen, unique = set(), []
    for t in runs:
        t["run_id"] = run_id(t)
        if t["run_id"] not in seen:
            seen.add(t["run_id"])
            unique.append(t)
    for i, t in enumerate(unique):
        t["index"] = i
    return unique
