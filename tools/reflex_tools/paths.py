"""Where things are: the repo, the service executables, the LCM tools and the generated types."""
from __future__ import annotations

import glob
import os
import shutil
import sys
from pathlib import Path

REPO = Path(os.environ.get("REFLEX_REPO", Path(__file__).resolve().parents[2]))

CHANNELS_FILE = REPO / "lcmtypes" / "channels.txt"


# The sources that sign messages, index = the trailer's source byte (reflex::service::Source,
# auth.h); lcmtypes/channels.cmake writes the same list into reflex/channels.h (tests compare).
SOURCES = ("none", "bridge", "estimator", "detector", "safety", "operator")


def read_channels(path: Path = CHANNELS_FILE) -> list[tuple[str, str, str, tuple[str, ...]]]:
    """(name, channel, message type, publishers) of each line of lcmtypes/channels.txt, the one
    channel list (the C++ side is generated from it at build time: reflex/channels.h)."""
    out = []
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise SystemExit(f"{path}: cannot read the channel list: {e.strerror}") from None
    for i, line in enumerate(text.splitlines(), 1):
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split()
        if (len(parts) != 4 or not parts[1].startswith("REFLEX_") or not parts[2].endswith("_t")
                or any(parts[0] == o[0] for o in out)):
            raise SystemExit(f"{path}:{i}: expected `name REFLEX_CHANNEL type_t publisher[,publisher...]` "
                             f"(each name once), got {line!r}")
        pubs = tuple(parts[3].split(","))
        for p in pubs:
            if p not in SOURCES[1:]:
                raise SystemExit(f"{path}:{i}: channel {parts[1]}: publisher {p!r}: expected one of "
                                 f"{', '.join(SOURCES[1:])}")
        if len(set(pubs)) != len(pubs):
            raise SystemExit(f"{path}:{i}: channel {parts[1]}: a publisher twice in {parts[3]!r}")
        out.append((parts[0], parts[1], parts[2], pubs))
    return out


_CHANNEL_LIST = read_channels()
CHANNELS = {name: chan for name, chan, _, _ in _CHANNEL_LIST}      # {"joints": "REFLEX_JOINTS", ...}
CHANNEL_TYPES = {chan: typ for _, chan, typ, _ in _CHANNEL_LIST}  # {"REFLEX_JOINTS": "joints_t", ...}
# Who may sign each channel: {"REFLEX_JOINTS": ("bridge",), ...} (auth.CHANNEL_SOURCES).
CHANNEL_PUBLISHERS = {chan: pubs for _, chan, _, pubs in _CHANNEL_LIST}
# CH_JOINTS, CH_IMU, ...: one per line of the list (adding a channel there adds its CH_ here).
globals().update({f"CH_{name.upper()}": chan for name, chan in CHANNELS.items()})
ISOLATED_URL = "udpm://239.255.76.67:7667?ttl=0"
SERVICES = ("bridge", "estimator", "detector", "safety", "calib")


def bin_dir() -> Path:
    """Service executables: $REFLEX_BIN, default <repo>/build/bin."""
    return Path(os.environ.get("REFLEX_BIN", REPO / "build" / "bin"))


def service_exe(name: str) -> Path:
    return bin_dir() / f"reflex-{name}"


def have_services(names=("bridge", "estimator", "detector", "safety")) -> list[str]:
    """Names of the services whose executable is missing."""
    return [n for n in names if not os.access(service_exe(n), os.X_OK)]


def venv_bin() -> Path:
    """The directory of the running interpreter's scripts (the .venv's bin)."""
    return Path(sys.executable).parent


def lcm_tool(name: str) -> str:
    """An LCM command-line tool (lcm-logger, lcm-logplayer, lcm-spy) from the lcm wheel."""
    try:
        import lcm  # noqa: WPS433

        cand = Path(lcm.LCM_BIN_DIR) / name
        if os.access(cand, os.X_OK):
            return str(cand.resolve())
    except Exception:  # pragma: no cover - wheel layout differs
        pass
    for cand in (venv_bin() / name, REPO / ".venv" / "bin" / name):
        if os.access(cand, os.X_OK):
            return str(cand)
    found = shutil.which(name)
    if not found:
        raise FileNotFoundError(f"{name} not found (the lcm wheel in .venv provides it; run tools/setup.sh)")
    return found


def lcmgen_dirs() -> list[Path]:
    env = os.environ.get("REFLEX_LCMGEN")
    dirs = [Path(env)] if env else []
    dirs.append(bin_dir().parent / "lcmgen")
    dirs += [REPO / "build" / "lcmgen", REPO / "build-tools" / "lcmgen"]
    return dirs


def ensure_types():
    """Imports the lcm-gen generated package `reflex` (build/lcmgen is put on .venv's path by setup.sh;
    fall back to the build dirs so the tools also work from a fresh build dir)."""
    try:
        import reflex  # noqa: F401
        from reflex import joints_t  # noqa: F401

        return reflex
    except ImportError:
        pass
    for d in lcmgen_dirs():
        if (d / "reflex" / "joints_t.py").exists():
            sys.path.insert(0, str(d))
            sys.modules.pop("reflex", None)
            import reflex  # noqa: F811

            return reflex
    raise ImportError("generated LCM types (package reflex) not found: build the project (make build)")


def java_classpath() -> str:
    """CLASSPATH for lcm-spy: lcm.jar (and its chart libraries) plus the project's types jar."""
    jars = []
    for d in lcmgen_dirs():
        j = d.parent / "share" / "java" / "reflex_lcmtypes.jar"
        if j.exists():
            jars.append(str(j))
            break
    try:
        import lcm

        share = Path(lcm.__file__).resolve().parent.parent / "share" / "java"
    except Exception:  # pragma: no cover
        share = Path(glob.glob(str(REPO / ".venv/lib/python3*/site-packages/share/java"))[0])
    jars += sorted(glob.glob(str(share / "*.jar")))
    return ":".join(jars)


def types_jar() -> Path | None:
    for d in lcmgen_dirs():
        j = d.parent / "share" / "java" / "reflex_lcmtypes.jar"
        if j.exists():
            return j
    return None


def version() -> dict:
    """The project version (the top CMakeLists' project()) and the checkout's commit, for the
    summaries (which code made these numbers)."""
    import re
    import subprocess

    ver = None
    try:
        m = re.search(r"project\(reflex VERSION ([0-9.]+)", (REPO / "CMakeLists.txt").read_text())
        ver = m.group(1) if m else None
    except OSError:
        pass
    commit = None
    try:
        r = subprocess.run(["git", "-C", str(REPO), "describe", "--always", "--dirty", "--abbrev=12"],
                           capture_output=True, text=True, timeout=10)
        commit = r.stdout.strip() or None if r.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        pass
    return {"reflex": ver, "commit": commit}
