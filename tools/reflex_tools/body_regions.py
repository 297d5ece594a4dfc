"""ISO/TS 15066:2016 Annex A body regions, read from the repository's one table
(config/iso_ts15066_regions.yaml: our reading of Tables A.2 and A.3). The bridge sets the
obstacle's stiffness from it (obstacle.body_region), the run summary states the region's force
limits, and the campaign report reads its limits from here."""
from __future__ import annotations

import math
from functools import lru_cache
from pathlib import Path

import yaml

from .paths import REPO

TABLE = REPO / "config" / "iso_ts15066_regions.yaml"
FIELDS = ("name", "spring_N_per_mm", "mass_kg", "quasi_static_N", "transient_N", "upper_limb")


class RegionError(ValueError):
    pass


@lru_cache(maxsize=4)
def load(path: str | None = None) -> dict:
    """region key -> its row (the FIELDS), checked: every field present, numbers positive."""
    p = Path(path) if path else TABLE
    doc = yaml.safe_load(p.read_text())
    regions = (doc or {}).get("regions")
    if not isinstance(regions, dict) or not regions:
        raise RegionError(f"{p}: expected a mapping 'regions' of body regions")
    for key, row in regions.items():
        missing = [f for f in FIELDS if f not in (row or {})]
        if missing:
            raise RegionError(f"{p}: region '{key}': missing {', '.join(missing)}")
        for f in ("spring_N_per_mm", "mass_kg", "quasi_static_N"):
            if not (isinstance(row[f], (int, float)) and row[f] > 0):
                raise RegionError(f"{p}: region '{key}': {f} expected a positive number, got {row[f]!r}")
    return regions


def nearest_upper_limb(stiffness_N_per_m: float) -> str:
    """The upper-limb region whose effective spring constant is nearest (in ratio) to an
    obstacle's stiffness: the obstacle stands for that part of a person."""
    reg = {k: r for k, r in load().items() if r["upper_limb"]}
    k = stiffness_N_per_m / 1e3
    return min(reg, key=lambda r: abs(math.log(k / reg[r]["spring_N_per_mm"])))


def _scenario_obstacle(scenario_file, sets) -> dict:
    doc = {}
    if scenario_file:
        try:
            doc = yaml.safe_load(Path(scenario_file).read_text()) or {}
        except (OSError, yaml.YAMLError, UnicodeDecodeError):
            doc = {}
    ob = dict(doc.get("obstacle") or {}) if isinstance(doc, dict) else {}
    for s in sets or ():
        key, _, val = str(s).partition("=")
        if key.startswith("obstacle."):
            ob[key[len("obstacle."):]] = yaml.safe_load(val)
    return ob


def region_report(peak_force_n, scenario_file=None, sets=()) -> dict | None:
    """The summary's contact.iso section: the region the obstacle stands for (its body_region, or
    else the upper-limb region nearest its stiffness), its limits, and whether the peak exceeded
    them. None when the scenario has no obstacle."""
    ob = _scenario_obstacle(scenario_file, sets)
    if not ob.get("enabled"):
        return None
    table = load()
    key = ob.get("body_region") or ""
    if key:
        source = "obstacle.body_region"
    else:
        key = nearest_upper_limb(float(ob.get("stiffness_N_per_m", 75000.0)))
        source = "nearest upper-limb spring constant to obstacle.stiffness_N_per_m"
    if key not in table:
        raise RegionError(f"obstacle.body_region: expected one of {', '.join(table)}, got {key!r}")
    r = table[key]
    qs, tr = float(r["quasi_static_N"]), r["transient_N"]
    pk = peak_force_n if peak_force_n is not None and math.isfinite(peak_force_n) else None
    return {"region": key, "name": r["name"], "source": source, "spring_N_per_mm": r["spring_N_per_mm"],
            "mass_kg": r["mass_kg"], "quasi_static_limit_n": qs,
            "transient_limit_n": None if tr is None else float(tr),
            "above_quasi_static": None if pk is None else pk > qs,
            "above_transient": None if pk is None else (True if tr is None and pk > 0 else pk > float(tr or 0))}
