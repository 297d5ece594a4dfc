"""The kernel-side channel filter (services/common/.../channel_filter.h) passes only the channels
subscribed through service::subscribe: a service that called lcm.subscribe directly would have
that channel dropped in the kernel. This keeps every service on the one path."""
from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
DIRECT = re.compile(r"\.\s*subscribe\s*\(|->\s*subscribe\s*\(")


def test_services_subscribe_only_through_the_filter():
    offenders = []
    for p in sorted((REPO / "services").rglob("*")):
        # the mechanism itself: channel_filter.h, and runtime.h's service::subscribe
        if p.suffix not in (".cpp", ".h", ".hpp") or p.name in ("channel_filter.h", "runtime.h"):
            continue
        for n, line in enumerate(p.read_text().splitlines(), 1):
            if DIRECT.search(line) and "service::subscribe" not in line:
                offenders.append(f"{p.relative_to(REPO)}:{n}: {line.strip()}")
    assert not offenders, "subscribe through service::subscribe (channel filter):\n" + "\n".join(offenders)


def test_the_check_can_fail():
    assert DIRECT.search("  lcm_.subscribe(service::channel::kJoints, &X::on, this)")
    assert DIRECT.search("lcm->subscribe(\"A\", &H::on, &h);")
