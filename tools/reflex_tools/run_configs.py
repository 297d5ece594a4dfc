"""Configs and overrides the runs of a suite or a campaign are made with: the detector config with
derived thresholds, and the overrides of a longer contact-free run. Both the suite and the campaign
use them; here, so that neither imports the other for them (tests/tools/test_import_graph.py)."""
from __future__ import annotations

from pathlib import Path

import yaml

from . import atomic
from .paths import REPO


def write_detector_config(thresholds: dict, path: Path, base: Path | None = None):
    """A detector config with the derived thresholds on top of config/detector.yaml."""
    base = base or (REPO / "config" / "detector.yaml")
    doc = {}
    if base.exists():
        doc = yaml.safe_load(base.read_text()) or {}
    doc["thresholds"] = {m: [round(float(v), 6) for v in t] for m, t in thresholds.items()}
    atomic.write_text(path, "# thresholds derived by `reflex scenario suite` from contact_free_rectangle "
                      "(factor applied)\n" + yaml.safe_dump(doc, sort_keys=False))


def free_sets(seconds: float | None) -> list[str]:
    """Overrides that make the contact-free rectangle `seconds` long (lapped, ~1.9 s per lap)."""
    if not seconds:
        return []
    return [f"duration_s={seconds:g}", f"trajectory.laps={int(seconds / 1.8) + 1}"]
