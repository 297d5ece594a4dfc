"""One command-line grammar for every C++ program (services/common cli.h, issue 16): each built
program answers --version and --help (the flags and the exit-code table, exit 0), takes a flag as
`--x v` and as `--x=v` alike, refuses an unknown flag with exit 2, and exits 2 on a bad config
file (a config error exits 2 everywhere). Nothing here opens LCM or a network interface: every
run ends before that. The benchmarks (every build/bin/bench-*) answer --version and --help (what
they measure, their flags, the exit codes); they are never run here."""
from __future__ import annotations

import re
import subprocess

import pytest

from reflex_tools import paths

EXIT_TABLE = "Exit codes:\n  0  done"
MISSING = "/nonexistent/reflex-cli-test.yaml"

# program -> (arguments before the flag, the config flag, its bad value, what stderr names)
BAD_CONFIG = {
    "bridge": ([], "scenario", MISSING, MISSING),
    "estimator": ([], "config", MISSING, MISSING),
    "detector": ([], "config", MISSING, MISSING),
    "safety": ([], "config", MISSING, MISSING),
    "inproc": ([], "scenario", MISSING, MISSING),
    "record": (["--out", "{tmp}/x.lcmlog"], "lcm-url", "udpm://10.1.2.3:7667", "not multicast"),
    "calib": (["imu", "--log", "{tmp}/x.lcm", "--out", "{tmp}/imu.yaml"], "robot", MISSING, MISSING),
    "model-check": ([], "robot", MISSING, MISSING),
    "ethercat-check": ([], "config", MISSING, MISSING),
    "ethercat-emu": (["--interface", "lo"], "config", MISSING, MISSING),
}
# --help of the program (reflex-calib: of a sub-command, whose flags it lists)
HELP_ARGS = {"calib": ["imu", "--help"]}
PROGRAMS = sorted(BAD_CONFIG)


# bench-* -> the flags its --help must list (beside --help and --version)
BENCH_FLAGS = {
    "bench-auth": [],
    "bench-bridge": ["--scenario FILE", "--seconds S", "--repeats N", "--out DIR"],
    "bench-core": [],
    "bench-detector": [],
    "bench-estimator": [],
    "bench-ethercat": ["--seconds S", "--fifo PRIO", "--cpu N"],  # built with the EtherCAT master only
    "bench-fuzz": ["--per-type N", "--log-files N", "--seed S", "--type NAME"],
    "bench-inproc": ["--scenario NAME"],
    "bench-safety": [],
    "bench-transport": ["--rounds-lockstep N", "--rounds-paced N"],
}
BENCHES = sorted(BENCH_FLAGS)


def exe(name: str):
    p = paths.bin_dir() / (name if name.startswith("bench-") else f"reflex-{name}")
    if not p.exists():
        pytest.skip(f"{p} not built")
    return p


def run(name: str, *args: str, tmp=None) -> subprocess.CompletedProcess:
    argv = [str(exe(name)), *(a.replace("{tmp}", str(tmp)) for a in args)]
    # No key file and a memq URL in the environment: nothing may reach a network even if a
    # program got past its configuration.
    env = {"PATH": "/usr/bin:/bin", "LCM_DEFAULT_URL": "memq://"}
    return subprocess.run(argv, capture_output=True, text=True, timeout=60, env=env)


@pytest.mark.parametrize("name", PROGRAMS)
def test_version(name):
    r = run(name, "--version")
    assert r.returncode == 0, r.stderr
    assert re.fullmatch(rf"reflex-{name} {re.escape(paths.version()['reflex'])} \(git [0-9a-z-]+\)\n", r.stdout)


@pytest.mark.parametrize("name", PROGRAMS)
def test_help_lists_the_flags_and_the_exit_codes(name):
    r = run(name, *HELP_ARGS.get(name, ["--help"]))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"Usage: reflex-{name}"), r.stdout[:200]
    assert "--flag VALUE and --flag=VALUE alike" in r.stdout
    assert EXIT_TABLE in r.stdout and "  2  refused before any work" in r.stdout
    assert f"--{BAD_CONFIG[name][1]} " in r.stdout  # the flag the next tests use


def test_calib_overview_names_the_exit_codes():
    r = run("calib", "--help")
    assert r.returncode == 0 and EXIT_TABLE in r.stdout
    for cmd in ("imu", "dynamics", "excitation", "imu-model", "thresholds"):
        assert f"reflex-calib {cmd} " in r.stdout


@pytest.mark.parametrize("name", PROGRAMS)
def test_bad_config_exits_2_in_both_flag_forms(name, tmp_path):
    before, flag, value, named = BAD_CONFIG[name]
    spaced = run(name, *before, f"--{flag}", value, tmp=tmp_path)
    joined = run(name, *before, f"--{flag}={value}", tmp=tmp_path)
    assert spaced.returncode == 2, spaced.stderr
    assert named in spaced.stderr, spaced.stderr
    # the same flag, the same refusal, whichever form
    assert (joined.returncode, joined.stderr) == (spaced.returncode, spaced.stderr)


@pytest.mark.parametrize("name", PROGRAMS)
def test_unknown_flag_and_missing_value_exit_2(name, tmp_path):
    before = BAD_CONFIG[name][0]
    r = run(name, *before, "--no-such-flag=1", tmp=tmp_path)
    assert r.returncode == 2 and "unknown flag '--no-such-flag'" in r.stderr, r.stderr
    r = run(name, *before, f"--{BAD_CONFIG[name][1]}", tmp=tmp_path)
    assert r.returncode == 2 and "needs a value" in r.stderr, r.stderr


def test_a_good_value_in_the_joined_form_runs():
    """--robot=FILE reaches the same code as --robot FILE: the model check passes on the bench."""
    r = run("model-check", "--robot=config/robots/imes_bench.yaml")
    assert r.returncode == 0 and "result: PASS" in r.stdout, r.stdout + r.stderr


def test_every_built_benchmark_is_checked():
    built = sorted(p.name for p in paths.bin_dir().glob("bench-*"))
    if not built:
        pytest.skip(f"no bench-* in {paths.bin_dir()}")
    assert set(built) <= set(BENCH_FLAGS), f"not in BENCH_FLAGS: {sorted(set(built) - set(BENCH_FLAGS))}"


@pytest.mark.parametrize("name", BENCHES)
def test_bench_version(name):
    r = run(name, "--version")
    assert r.returncode == 0, r.stderr
    assert re.fullmatch(rf"{name} {re.escape(paths.version()['reflex'])} \(git [0-9a-z-]+\)\n", r.stdout), r.stdout


@pytest.mark.parametrize("name", BENCHES)
def test_bench_help_says_what_it_measures_its_flags_and_the_exit_codes(name):
    r = run(name, "--help")
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith(f"Usage: {name} [options]"), r.stdout[:200]
    # a paragraph on what it measures between the usage line and the options
    about = r.stdout.split("\n\n")[1]
    assert not about.startswith("Options") and len(about) > 80, about
    assert "--flag VALUE and --flag=VALUE alike" in r.stdout
    assert EXIT_TABLE in r.stdout and "  2  refused before any work" in r.stdout
    for flag in ["--help", "--version", *BENCH_FLAGS[name]]:
        assert f"  {flag}" in r.stdout, f"{name} --help does not list {flag}:\n{r.stdout}"
    assert r.stderr == ""
