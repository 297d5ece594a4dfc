"""`reflex spy --check DIR`: the headless acceptance check of lcm-spy. Inside a private namespace it
starts Xvfb and lcm-spy with the project's CLASSPATH, runs a scenario, and judges every fingerprint
seen on the REFLEX_* channels by lcm-spy's own type database. It runs a scenario, so it imports the
scenario runner; the runner imports only spy.py (the CLI side), never this module."""
from __future__ import annotations

import os
import re
import shutil
import struct
import subprocess
import threading
import time
from pathlib import Path

from .netns import in_netns, isolated_url
from .paths import ensure_types, types_jar
from .scenario import run_scenario
from .spy import spy_command, spy_env


def jar_fingerprints(jar: Path) -> dict[str, int]:
    """Class name -> LCM fingerprint of the types in a jar, via the Python types of the same name
    (lcm-gen makes both from the same .lcm files, so the fingerprints agree)."""
    import zipfile

    t = ensure_types()
    out = {}
    with zipfile.ZipFile(jar) as z:
        for n in z.namelist():
            if n.startswith("reflex/") and n.endswith(".class") and "$" not in n:
                cls = n[len("reflex/"):-len(".class")]
                py = getattr(t, cls, None)
                if py is not None:
                    out["reflex." + cls] = struct.unpack(">q", py._get_packed_fingerprint())[0]
    return out


def xwd_to_png(xwd: Path, png: Path) -> bool:
    """Converts Xvfb's -fbdir frame buffer (XWD format, 24/32 bpp TrueColor) to a PNG."""
    import numpy as np

    data = xwd.read_bytes()
    h = struct.unpack(">25I", data[:100])
    header_size, ncolors = h[0], h[19]
    width, height, byte_order, bpp, bpl = h[4], h[5], h[7], h[11], h[12]
    if bpp != 32:
        return False
    off = header_size + 12 * ncolors
    px = np.frombuffer(data, dtype=np.uint8, count=bpl * height, offset=off).reshape(height, bpl)
    px = px[:, : width * 4].reshape(height, width, 4)
    rgb = px[:, :, [2, 1, 0]] if byte_order == 0 else px[:, :, [1, 2, 3]]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plt.imsave(str(png), np.ascontiguousarray(rgb))
    return True


class BusFingerprints:
    """Fingerprints seen per channel on the bus (first 8 bytes of every message)."""

    def __init__(self, url):
        import lcm

        self.lc = lcm.LCM(url)
        self.seen: dict[str, set] = {}
        self._stop = False
        self.lc.subscribe(".*", self._on)
        self.th = threading.Thread(target=self._spin, daemon=True)
        self.th.start()

    def _on(self, ch, data):
        if len(data) >= 8:
            self.seen.setdefault(ch, set()).add(struct.unpack(">q", data[:8])[0])

    def _spin(self):
        while not self._stop:
            self.lc.handle_timeout(50)

    def close(self):
        self._stop = True
        self.th.join(timeout=1)


def spy_check(out: Path, scenario: str = "platform_collision", mode: str = "realtime", sets=(),
              settle_s: float = 6.0) -> dict:
    """Inside a private namespace: Xvfb, lcm-spy with the project's CLASSPATH, and a scenario run.
    lcm-spy prints 'Found <class>' for every LCM type it finds on CLASSPATH; a row shows an unknown
    type when a channel's fingerprint matches none of them. So: every project type must be found,
    and every fingerprint seen on a REFLEX_* channel must belong to a found type. A screenshot of
    lcm-spy's window is saved as spy.png."""
    if not in_netns():
        raise SystemExit("spy_check runs inside a private namespace")
    out.mkdir(parents=True, exist_ok=True)
    jar = types_jar()
    if jar is None:
        raise SystemExit("reflex_lcmtypes.jar not built")
    url = isolated_url()
    disp = f":{90 + os.getpid() % 400}"
    fb = out / "fb"
    fb.mkdir(exist_ok=True)
    xvfb = subprocess.Popen([shutil.which("Xvfb") or "Xvfb", disp, "-screen", "0", "1280x800x24", "-fbdir",
                             str(fb), "-nolisten", "tcp"], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    spy_out = open(out / "lcm-spy.stdout", "w")
    spy = None
    bus = BusFingerprints(url)
    try:
        time.sleep(1.0)
        env = spy_env()
        env["DISPLAY"] = disp
        spy = subprocess.Popen(spy_command(url), stdout=spy_out, stderr=subprocess.STDOUT, env=env,
                               start_new_session=True)
        time.sleep(settle_s)          # the JVM starts and scans CLASSPATH
        summary = run_scenario(scenario, out / "run", sets=sets, mode=mode, progress=False)
        time.sleep(1.0)
        shot = out / "spy.png"
        ok_shot = xwd_to_png(fb / "Xvfb_screen0", shot) if (fb / "Xvfb_screen0").exists() else False
    finally:
        bus.close()
        if spy is not None:
            spy.terminate()
            try:
                spy.wait(timeout=5)
            except subprocess.TimeoutExpired:
                spy.kill()
        spy_out.close()
        xvfb.terminate()
        xvfb.wait(timeout=5)
    text = (out / "lcm-spy.stdout").read_text(errors="replace")
    m = re.search(r"^Found (\d+) LCM types", text, re.M)
    n_found = int(m.group(1)) if m else None
    want = jar_fingerprints(jar)
    # lcm-spy's own type database (lcm.spy.LCMTypeDatabase, what fills its "Type" column) on the
    # fingerprints seen on every REFLEX_* channel
    fps = sorted({fp for ch, v in bus.seen.items() if ch.startswith("REFLEX_") for fp in v})
    lookup = spy_lookup(fps, out)
    unknown_rows = {ch: sorted(str(fp) for fp in v if lookup.get(fp) in (None, "UNKNOWN"))
                    for ch, v in bus.seen.items() if ch.startswith("REFLEX_")}
    unknown_rows = {k: v for k, v in unknown_rows.items() if v}
    decoded = {ch: sorted({lookup.get(fp) for fp in v}) for ch, v in bus.seen.items() if ch.startswith("REFLEX_")}
    missing = sorted(set(want) - {c for c in lookup.values()} - {"reflex.wrench_entry_t", "reflex.reset_t"})
    return {"spy_found_types": n_found, "project_types": sorted(want), "decoded": decoded,
            "missing_types": [] if n_found is not None and n_found >= len(want) else missing or ["(count)"],
            "channels": sorted(bus.seen), "unknown_rows": unknown_rows,
            "screenshot": str(out / "spy.png") if ok_shot else None, "scenario_exit": summary["run"]["exit_status"],
            "spy_alive_until_end": spy is not None and spy.returncode in (None, -15, 143, 0)}


SPY_LOOKUP_JAVA = """import lcm.spy.LCMTypeDatabase;
public class SpyLookup {
  public static void main(String[] args) {
    LCMTypeDatabase db = new LCMTypeDatabase();
    for (String a : args) {
      Class c = db.getClassByFingerprint(Long.parseLong(a));
      System.out.println("FP " + a + " " + (c == null ? "UNKNOWN" : c.getName()));
    }
  }
}
"""


def spy_lookup(fps, workdir: Path) -> dict:
    """Fingerprint -> class name as lcm-spy's LCMTypeDatabase resolves it on our CLASSPATH."""
    src = workdir / "SpyLookup.java"
    src.write_text(SPY_LOOKUP_JAVA)
    env = spy_env()
    javac = shutil.which("javac")
    if not javac or not fps:
        return {}
    subprocess.run([javac, "-nowarn", "-cp", env["CLASSPATH"], "-d", str(workdir), str(src)], check=True,
                   capture_output=True, env=env)
    r = subprocess.run(["java", "-Djava.awt.headless=true", "-cp", env["CLASSPATH"] + ":" + str(workdir),
                        "SpyLookup"] + [str(f) for f in fps], capture_output=True, text=True, env=env, timeout=120)
    out = {}
    for ln in r.stdout.splitlines():
        if ln.startswith("FP "):
            _, fp, name = ln.split()
            out[int(fp)] = name
    return out
