"""The launcher reports a crashing child, names it, and cleans up the others (SIGINT, then SIGKILL).
Runs inside a private network namespace (the dummies publish their status over udpm)."""
import os
import signal
import subprocess
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie of an exited process is not "alive"
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _up(netns_run, python, tmp_path, die, extra=()):
    cmd = [netns_run, python, "-m", "reflex_tools.cli", "up", str(HERE / "data" / "crash.yaml"),
           "--var", f"PYTHON={python}", "--var", f"TESTDIR={HERE}", "--var", f"OUT={tmp_path}",
           "--var", f"DIE={die}", *extra]
    return cmd


def test_crashing_child_is_named_and_others_cleaned_up(netns_run, python, tmp_path):
    t0 = time.monotonic()
    r = subprocess.run(_up(netns_run, python, tmp_path, die=1.0), capture_output=True, text=True, timeout=60)
    out = r.stdout + r.stderr
    assert r.returncode != 0, out
    assert "crasher died (exit status 7)" in out, out
    # ready detection from status messages, prefixed output
    for n in ("alpha", "crasher", "stubborn"):
        assert f"[{n:<8}] ready after" in out, out
    assert "[alpha   ] alpha starting" in out
    # alpha got SIGINT and stopped cleanly; stubborn ignored it and was killed after the timeout
    assert (tmp_path / "alpha.sigint").exists()
    assert "alpha stopped cleanly" in out
    assert (tmp_path / "stubborn.sigint").exists()
    assert "stubborn" in out and "SIGKILL" in out
    for n in ("alpha", "crasher", "stubborn"):
        assert not _alive(int((tmp_path / f"{n}.pid").read_text())), n
    assert time.monotonic() - t0 < 30


def test_sigterm_stops_everything_cleanly(netns_run, python, tmp_path):
    p = subprocess.Popen(_up(netns_run, python, tmp_path, die=0), stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True)
    # wait for all three to be ready
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and not (tmp_path / "stubborn.pid").exists():
        time.sleep(0.1)
    time.sleep(1.0)
    p.send_signal(signal.SIGTERM)
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 128 + signal.SIGTERM, out
    assert "SIGTERM: stopping all services" in out
    assert "alpha stopped cleanly" in out
    for n in ("alpha", "crasher", "stubborn"):
        assert not _alive(int((tmp_path / f"{n}.pid").read_text())), n


def test_missing_status_is_a_start_failure(netns_run, python, tmp_path):
    y = tmp_path / "silent.yaml"
    y.write_text(f"""ready_timeout_s: 2
stop_timeout_s: 1
processes:
  - name: silent
    command: {python}
    args: [{HERE}/dummy_service.py, --name, silent, --dir, "{tmp_path}", --no-status]
""")
    r = subprocess.run([netns_run, python, "-m", "reflex_tools.cli", "up", str(y)], capture_output=True,
                       text=True, timeout=30)
    assert r.returncode != 0
    assert "no status message from service 'silent'" in r.stdout + r.stderr
    assert not _alive(int((tmp_path / "silent.pid").read_text()))


def test_launch_file_errors_name_the_key(python, tmp_path):
    y = tmp_path / "bad.yaml"
    y.write_text("processes:\n  - name: x\n    command: true\n    colour: red\n")
    r = subprocess.run([python, "-m", "reflex_tools.cli", "up", str(y)], capture_output=True, text=True, timeout=30)
    assert r.returncode == 2
    assert "colour" in r.stderr and "processes[0]" in r.stderr


def test_on_start_hook_sees_each_child_before_it_is_waited_for(python, tmp_path):
    """Launcher(on_start=...) is called once per process, in start order, with that process's
    Popen, as soon as it runs (before its readiness wait): what the scenario runner starts its
    fault plan and wall-clock limit on."""
    import io

    from reflex_tools.launch import Launcher, ProcSpec

    seen = []
    specs = [ProcSpec("first", python, ["-c", "import time; time.sleep(5)"], ready="delay:0.5"),
             ProcSpec("second", python, ["-c", "pass"], ready="none", ends_run=True)]
    launcher = Launcher(specs, log_dir=tmp_path, out=io.StringIO(),
                        on_start=lambda spec, p: seen.append((spec.name, p.pid, time.monotonic())))
    assert launcher.run() == 0
    assert [n for n, _, _ in seen] == ["first", "second"]
    for name, pid, t in seen:
        assert pid == launcher.procs[name].pid
        assert launcher.started_at[name] <= t
    assert seen[0][2] < launcher.ready_at["first"] - 0.4   # called before the 0.5 s readiness delay
