"""Conventions of the `reflex` command line: one isolation flag (--isolate/--no-isolate) with the
old spelling kept as a hidden alias that warns, -q/-v on every subcommand, `scenario list`, colour
only on a terminal and never with NO_COLOR, no internal wording in the help texts."""
from __future__ import annotations

import argparse
import io
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from reflex_tools import cli
from reflex_tools.launch import Launcher, ProcSpec
from tools_helpers import reflex

REPO = Path(__file__).resolve().parents[2]
ANSI = re.compile(r"\x1b\[[0-9;]*m")
INTERNAL = re.compile(r"\bissues?\s*#?\d+|\(issue|\bsection \d+ of the issue", re.I)


def leaves(ap, path=("reflex",)):
    subs = [a for a in ap._actions if isinstance(a, argparse._SubParsersAction)]
    if not subs:
        yield path, ap
        return
    for name, sp in subs[0].choices.items():
        yield from leaves(sp, path + (name,))


def test_every_subcommand_has_quiet_and_verbose():
    seen = list(leaves(cli.parser()))
    assert len(seen) >= 14, [p for p, _ in seen]
    for path, p in seen:
        opts = {o for a in p._actions for o in a.option_strings}
        assert {"-q", "--quiet", "-v", "--verbose"} <= opts, " ".join(path)
        with pytest.raises(SystemExit):   # one or the other, not both
            with _no_stderr():
                p.parse_args(["-q", "-v"])


class _no_stderr:
    def __enter__(self):
        self.old, sys.stderr = sys.stderr, io.StringIO()

    def __exit__(self, *exc):
        sys.stderr = self.old


def test_one_isolation_grammar_with_documented_defaults():
    ap = cli.parser()
    cases = {("up",): False, ("scenario", "run", "x", "--out", "o"): True,
             ("scenario", "suite", "--out", "o"): True, ("replay", "l"): True}
    for argv, default in cases.items():
        assert ap.parse_args(list(argv)).isolate is default, argv
        assert ap.parse_args(list(argv) + ["--isolate"]).isolate is True
        assert ap.parse_args(list(argv) + ["--no-isolate"]).isolate is False
    for path, p in leaves(ap):
        h = p.format_help()
        if "--isolate" in h:
            assert "--isolate, --no-isolate" in h and "default: --" in h, " ".join(path)
        assert "--isolated" not in h.replace("--isolated)", ""), " ".join(path)   # the alias is hidden


def test_deprecated_alias_warns_and_still_works():
    a = cli.parser().parse_args(["up", "--isolated"])
    assert a.isolate is True
    env = dict(os.environ)
    env.pop("REFLEX_IN_NETNS", None)
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "up", "--isolated", "--help"],
                       capture_output=True, text=True, timeout=60, env=env)
    assert r.returncode == 0
    assert "reflex up: warning: --isolated is deprecated; use --isolate" in r.stderr
    r = subprocess.run([sys.executable, "-m", "reflex_tools.cli", "up", "--isolate", "--help"],
                       capture_output=True, text=True, timeout=60, env=env)
    assert "deprecated" not in r.stderr


def test_no_internal_wording_in_help():
    texts = [(" ".join(path), p.format_help()) for path, p in leaves(cli.parser())]
    texts.append(("reflex", cli.parser().format_help()))
    for mod in ("bench_latency", "bench_record", "recordcheck", "player", "config_reference"):
        r = subprocess.run([sys.executable, "-m", f"reflex_tools.{mod}", "--help"], capture_output=True,
                           text=True, timeout=60)
        texts.append((mod, r.stdout))
    bad = [(w, INTERNAL.search(t).group(0)) for w, t in texts if INTERNAL.search(t)]
    assert not bad, bad


def test_scenario_list_one_line_each():
    r = reflex("scenario", "list")
    lines = r.stdout.strip().splitlines()
    files = sorted((REPO / "config" / "scenarios").glob("*.yaml"))
    assert [l.split()[0] for l in lines] == [f.stem for f in files]
    for line, f in zip(lines, files):
        doc = yaml.safe_load(f.read_text())
        name, cls, dur = line.split()[:3]
        assert cls == doc["contact_class"], line
        assert float(dur) == pytest.approx(float(doc["duration_s"])), line
    assert re.search(r"^platform_collision\s+collision\s+1\.2 s", r.stdout, re.M)
    q = reflex("scenario", "list", "--quiet")
    assert q.stdout == "" and q.returncode == 0


def _launcher_output(stream, env_no_color):
    old = os.environ.pop("NO_COLOR", None)
    try:
        if env_no_color is not None:
            os.environ["NO_COLOR"] = env_no_color
        lau = Launcher([ProcSpec("bridge", "/bin/true")], out=stream)
        lau.say("bridge", "hello")
        return lau.color
    finally:
        os.environ.pop("NO_COLOR", None)
        if old is not None:
            os.environ["NO_COLOR"] = old


def test_colour_only_on_a_terminal_and_never_with_no_color():
    master, slave = os.openpty()
    try:
        tty = os.fdopen(slave, "w", closefd=False)
        assert tty.isatty()
        assert _launcher_output(tty, None) is True
        tty.flush()
        got = os.read(master, 4096).decode()
        assert ANSI.search(got), repr(got)            # a terminal: coloured prefixes
        assert _launcher_output(tty, "1") is False     # NO_COLOR=1 (any non-empty value)
        tty.flush()
        got = os.read(master, 4096).decode()
        assert "hello" in got and not ANSI.search(got), repr(got)
        assert _launcher_output(tty, "") is True       # empty NO_COLOR: not set (no-color.org)
        tty.flush()
        os.read(master, 4096)
    finally:
        os.close(master)
        os.close(slave)
    buf = io.StringIO()                                 # not a terminal: never
    assert _launcher_output(buf, None) is False
    assert not ANSI.search(buf.getvalue())


def test_suite_exit_status_names_failed_checks():
    err = io.StringIO()
    assert cli.suite_exit_status({"ok": True, "checks": {"a": True, "b": False}, "report": "r.md"}, err) == 1
    assert "1 check(s) failed: b" in err.getvalue()
    assert cli.suite_exit_status({"ok": True, "checks": {"a": True}}, io.StringIO()) == 0
    assert cli.suite_exit_status({"ok": False, "checks": {"a": True}}, io.StringIO()) == 3


def test_version():
    exe = REPO / ".venv" / "bin" / "reflex"
    r = subprocess.run([str(exe), "--version"], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert re.fullmatch(r"reflex [0-9]+\.[0-9]+\.[0-9]+ \(git [0-9a-z-]+\)\n", r.stdout), r.stdout


class _ClosedPipe(io.StringIO):
    def write(self, text):
        raise BrokenPipeError(32, "Broken pipe")


def test_a_closed_pipe_is_no_error(monkeypatch):
    # the reader went away (`reflex scenario list | head -1` once the list outgrows the pipe):
    # exit 0 without a traceback
    monkeypatch.setattr(sys, "stdout", _ClosedPipe())
    assert cli.main(["scenario", "list"]) == 0
