"""Terminal conventions of the `reflex` command: colour only on a terminal and never with NO_COLOR
set to anything non-empty (https://no-color.org)."""
from __future__ import annotations

import os


def use_color(stream) -> bool:
    if os.environ.get("NO_COLOR", ""):
        return False
    try:
        return bool(stream.isatty())
    except (AttributeError, ValueError):   # a closed or foreign stream
        return False
