"""The detector's methods, named once: the momentum-observer gains come from the detector's own
config (config/detector.yaml `mo_gains_per_s`), named as the C++ detector names them
(core::mo_method_name: "mo_k" + the gain as %g writes it). Adding a gain to the detector config adds
it to every table and figure of the tools."""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

from .paths import REPO

DIRECT = ["direct_ekf", "direct_numeric"]
ORACLE = "oracle"
DETECTOR_CONFIG = REPO / "config" / "detector.yaml"


def mo_name(gain: float) -> str:
    """'mo_k135' for 135, 'mo_k12.5' for 12.5 (printf %g, as the detector writes it)."""
    return "mo_k%g" % float(gain)


@lru_cache(maxsize=None)
def mo_gains(config: str | Path = DETECTOR_CONFIG) -> tuple[float, ...]:
    import yaml

    data = yaml.safe_load(Path(config).read_text()) or {}
    g = data.get("mo_gains_per_s")
    if not isinstance(g, list) or not g:
        raise ValueError(f"{config}: mo_gains_per_s: expected a non-empty list of gains [1/s], got {g!r}")
    return tuple(float(x) for x in g)


def mo_methods(config: str | Path = DETECTOR_CONFIG) -> list[str]:
    return [mo_name(k) for k in mo_gains(config)]


def methods(config: str | Path = DETECTOR_CONFIG) -> list[str]:
    """Every method the detector publishes, in the order of its wrench_t."""
    return DIRECT + mo_methods(config)


def label(name: str) -> str:
    """Human-readable name of a method (tables, legends)."""
    fixed = {"direct_ekf": "direct (IMU, EKF)", "direct_numeric": "direct (numeric)",
             ORACLE: "oracle (true wrench)"}
    if name in fixed:
        return fixed[name]
    if name.startswith("mo_k"):
        return "MO k=" + name[4:]
    return name


# The paper's reference MO (Table II's comparison, k = 135) is drawn strongly, the others thin.
REFERENCE_MO = "mo_k135"


def plot_style(name: str, config: str | Path = DETECTOR_CONFIG) -> dict:
    if name == "direct_ekf":
        return dict(color="C3", lw=1.4, label="direct (EKF, IMU)")
    if name == "direct_numeric":
        return dict(color="C1", lw=0.9, label="direct (numeric)")
    if name == REFERENCE_MO:
        return dict(color="C0", lw=1.3, label=label(name))
    mos = [m for m in mo_methods(config) if m != REFERENCE_MO]
    i = mos.index(name) if name in mos else len(mos)
    palette = ["C4", "C5", "C6", "C8", "C9", "C7", "C2"]
    return dict(color=palette[i % len(palette)], lw=0.8, ls="--", label=label(name))


def paper_protocol_primary(config: str | Path | None = None) -> str:
    """The method that starts the reaction in the paper's protocol (Sec. V): the lowest MO gain,
    the slowest detector, so that every other method has detected when the robot reacts."""
    return mo_name(min(mo_gains(config or DETECTOR_CONFIG)))
