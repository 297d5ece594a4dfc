"""pytest set-up for the tools: the reflex_tools package (editable install, or tools/ on the path) and
the generated LCM types. Tests that need the C++ services skip with the reason only when
build/bin (or $REFLEX_BIN) lacks them; nothing else is skipped."""
import os
import shutil
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
if str(REPO / "tools") not in sys.path:
    sys.path.insert(0, str(REPO / "tools"))

from reflex_tools import paths  # noqa: E402

paths.ensure_types()


def netns_available() -> bool:
    return shutil.which("unshare") is not None and shutil.which("ip") is not None


@pytest.fixture
def need_services():
    missing = paths.have_services()
    if missing:
        pytest.skip(f"service executables not built: {', '.join('reflex-' + m for m in missing)} "
                    f"missing in {paths.bin_dir()}")


@pytest.fixture
def python():
    return sys.executable


@pytest.fixture
def netns_run():
    return str(REPO / "tools" / "netns-run")


@pytest.fixture
def repo():
    return REPO
