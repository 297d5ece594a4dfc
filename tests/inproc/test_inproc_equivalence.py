"""transport "inproc" against the reference: every shipped scenario (config/scenarios/*.yaml) run
both ways through `reflex scenario run` — the four service processes over udpm in lockstep (the CLI
isolates itself in a private network namespace, tools/netns-run's set-up) and reflex-inproc (the
same node classes in one process on memq://) — and the two logs compared message by message.

What is compared:
  - every data channel (REFLEX_JOINTS, IMU, TRUTH, STATE, WRENCH, CONTACT, SAFETY): the same channels,
    the same number of messages, in the same order per channel, every field of every message
    decoded and equal (floats bit for bit, NaN equal to NaN), except `publish_mono_us` (every type:
    the publisher's CLOCK_MONOTONIC at publish, wall clock by definition). The bytes themselves are
    not compared: the udpm run signs every message (ephemeral keys, an authentication trailer after
    the encoding whose MAC covers publish_mono_us); memq:// needs no keys and has no trailer.
  - REFLEX_STATUS, which is wall-clock paced (10 Hz and on change): per service, the final state and
    detail (the reason) and the sequence of distinct (state, detail) transitions (a change publishes
    at once, so its place in the flow of samples is causal), and the final counters except the
    wall-clock ones: answer_rtt_* (bridge: publish-to-answer round trip), auth_* (udpm only: the
    authentication's verdicts). cycle_time_us_*, overruns and utime of a status are not compared.
  - the two summaries' analysis (contact, methods, reaction, isolation, estimation), which is computed
    from the data channels only.
The excitation scenarios (excitation: 25 s, excitation_ident: 20 s) are shortened to 3 s of sample
time with `--set duration_s=3` (both transports alike); the others run as shipped. Two more cases run
platform_collision and chain_clamping with the bench profile, the paper's protocol and the UKF.
"""
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tools"))
from reflex_tools import paths  # noqa: E402
from reflex_tools.logread import iter_events  # noqa: E402

SCENARIOS = sorted(p.stem for p in (REPO / "config" / "scenarios").glob("*.yaml"))
SHORTEN_S = {"excitation": 3.0, "excitation_ident": 3.0}
DATA = {paths.CH_JOINTS: "joints_t", paths.CH_IMU: "imu_t", paths.CH_TRUTH: "truth_t",
        paths.CH_STATE: "state_t", paths.CH_WRENCH: "wrench_t", paths.CH_CONTACT: "contact_t",
        paths.CH_SAFETY: "safety_cmd_t"}
SKIP_FIELDS = {"publish_mono_us"}            # wall clock (CLOCK_MONOTONIC at publish)
SKIP_COUNTERS = ("answer_rtt_", "auth_")     # wall-clock round trip; udpm's authentication only


@pytest.fixture(scope="module")
def exes():
    missing = paths.have_services() + [m for m in ("inproc",) if not os.access(paths.service_exe(m), os.X_OK)]
    if missing:
        pytest.skip(f"not built: {', '.join('reflex-' + m for m in missing)} in {paths.bin_dir()}")


def run(name, out, *extra):
    env = dict(os.environ)
    env.pop("LCM_DEFAULT_URL", None)
    sets = ["--set", f"duration_s={SHORTEN_S[name]:g}"] if name in SHORTEN_S else []
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", name, "--out", str(out),
                        *sets, *extra], capture_output=True, text=True, timeout=600, env=env)
    assert r.returncode == 0, f"{name} {extra}: exit {r.returncode}\n{r.stdout[-3000:]}\n{r.stderr[-3000:]}"
    return json.loads((Path(out) / "summary.json").read_text())


def plain(v):
    """A decoded LCM message as nested dicts / lists, fields in declaration order."""
    if hasattr(v, "__slots__"):
        return {k: plain(getattr(v, k)) for k in v.__slots__ if k not in SKIP_FIELDS}
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    return v


def first_difference(a, b, where=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in a:
            d = first_difference(a[k], b.get(k), f"{where}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list) and isinstance(b, list):
        if len(a) != len(b):
            return f"{where}: length {len(a)} != {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y, f"{where}[{i}]")
            if d:
                return d
        return None
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return None
    if type(a) is not type(b) or a != b:
        return f"{where}: {a!r} != {b!r}"
    return None


def load(log):
    t = paths.ensure_types()
    data = {ch: [] for ch in DATA}
    status = {}
    for _, ch, raw in iter_events(str(log)):
        if ch in DATA:
            data[ch].append(plain(getattr(t, DATA[ch]).decode(raw)))
        elif ch == paths.CH_STATUS:
            m = t.status_t.decode(raw)
            s = status.setdefault(m.service, {"transitions": [], "counters": {}})
            if not s["transitions"] or s["transitions"][-1] != (m.state, m.detail):
                s["transitions"].append((m.state, m.detail))
            if m.seq >= s.get("seq", -1):
                s["seq"] = m.seq
                s["counters"] = {k: v for k, v in zip(m.counter_names, m.counter_values)
                                 if not k.startswith(SKIP_COUNTERS)}
    return data, status


# Beyond the shipped defaults: the bench profile (IMU delay and board rate, drive current loop,
# compliance, Hunt-Crossley pylon) with the paper's protocol (the lowest MO gain reacts) and the
# unscented filter: more state in every node, more room for an order dependence.
VARIANTS = {"default": (), "bench_paper_ukf": ("--set", "sim.profile=bench", "--protocol", "paper",
                                               "--svc-set", "estimator:ekf.kind=ukf")}
# Not here: the bridge-side drills (nan:, drop:imu). Over udpm they are not deterministic themselves
# (docs/design.md, "Transport inproc": the detector's upstream-stop window starts one sample earlier
# or later depending on whether the safety's FAULT status overtakes the state the fault came in).
CASES = [(n, "default") for n in SCENARIOS] + [("platform_collision", "bench_paper_ukf"),
                                               ("chain_clamping", "bench_paper_ukf")]


@pytest.mark.parametrize("name,variant", CASES)
def test_inproc_messages_equal_udpm(name, variant, tmp_path, exes):
    opts = VARIANTS[variant]
    su = run(name, tmp_path / "udpm", *opts)
    si = run(name, tmp_path / "inproc", "--transport", "inproc", *opts)
    assert su["run"]["transport"] == "udpm" and si["run"]["transport"] == "inproc"
    assert su["record"]["complete"], su["record"]        # the reference lost nothing
    assert si["record"]["complete"], si["record"]
    assert si["record"]["recorder"]["name"] == "reflex-inproc"
    du, stu = load(tmp_path / "udpm" / "run.lcmlog")
    di, sti = load(tmp_path / "inproc" / "run.lcmlog")
    for ch in DATA:
        a, b = du[ch], di[ch]
        assert len(a) == len(b), f"{name} {ch}: {len(a)} messages over udpm, {len(b)} inproc"
        for i, (x, y) in enumerate(zip(a, b)):
            d = first_difference(x, y)
            assert d is None, f"{name} {ch} message {i} (seq {x.get('seq')}): {d}"
    assert len(du[paths.CH_JOINTS]) == round(1000 * (SHORTEN_S.get(name) or su["duration_s"])), name
    assert sorted(stu) == sorted(sti) == ["bridge", "detector", "estimator", "safety"]
    for svc in stu:
        a, b = stu[svc], sti[svc]
        assert a["transitions"][-1] == b["transitions"][-1], f"{name} {svc}: final status"
        assert a["transitions"] == b["transitions"], f"{name} {svc}: status transitions"
        assert a["counters"] == b["counters"], f"{name} {svc}: final counters"
    for k in ("contact", "methods", "reaction", "isolation", "estimation", "samples", "duration_s"):
        d = first_difference(su[k], si[k], k)
        assert d is None, f"{name} summary: {d}"


def test_inproc_refuses_what_needs_processes(tmp_path, exes):
    for extra, why in ((["--fault", "kill:estimator@0.5"], "needs separate processes"),
                       (["--fault", "flood:joints@0.5"], "needs separate processes"),
                       (["--mode", "realtime"], "lockstep only")):
        r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "scenario", "run", "platform_collision",
                            "--out", str(tmp_path / "x"), "--transport", "inproc", *extra],
                           capture_output=True, text=True, timeout=120)
        assert r.returncode != 0 and why in r.stderr, (extra, r.stderr)
        assert not (tmp_path / "x" / "run.lcmlog").exists()
