"""`reflex scenario run NAME --backend ethercat`: the bridge's EtherCAT backend against the emulated
bus, the MuJoCo bench behind it (docs/hardware.md, "The EtherCAT backend").

Inside the run's private namespace a veth pair is made (ecm0: the master's port, ecs0: the bus);
reflex-ethercat-emu runs the scenario's world on ecs0 (its robot, obstacle, profile and seed) and
publishes REFLEX_TRUTH, the analysis's ground truth (evaluation in simulation only: the bridge of
a real robot publishes none); reflex-bridge --backend ethercat --mode realtime drives it through
SOEM on ecm0. Bus faults go to the emulator as `--at SAMPLE:COMMAND` (its world samples = the
bridge's samples until a frame is lost) or `wrong-identity:POS`.
"""
from __future__ import annotations

import os
import subprocess
from pathlib import Path

from .launch import ProcSpec
from .paths import REPO

MASTER_IF = "ecm0"
BUS_IF = "ecs0"
DEFAULT_HARDWARE = "config/hardware/imes_bench.yaml"
# the emulator's SCHED_FIFO priority above the pipeline's top (the bridge): the bridge's receive
# polls while the frame is out, the world must get the CPU then
EMU_PRIORITY_ABOVE = 1
BUS_COMMANDS = ("link-down", "drop", "fault", "fault-hold", "clear", "stall", "unstall", "leave-op", "quit")


class EthercatRunError(SystemExit):
    pass


def refuse(why: str):
    raise EthercatRunError(f"reflex scenario run --backend ethercat: {why}")


def parse_bus_faults(specs) -> list[str]:
    """'SAMPLE:COMMAND' (e.g. '400:drop 5', '400:fault 2', '400:link-down 100', '400:stall',
    '400:leave-op 2' / '400:leave-op 2 preop') or
    'wrong-identity:POS' -> the emulator's arguments."""
    args: list[str] = []
    for s in specs or ():
        head, sep, rest = str(s).partition(":")
        if not sep or not rest:
            refuse(f"--bus-fault {s!r}: expected SAMPLE:COMMAND or wrong-identity:POS")
        if head == "wrong-identity":
            if not rest.isdigit() or not 1 <= int(rest) <= 4:
                refuse(f"--bus-fault {s!r}: expected a bus position 1..4")
            args += ["--wrong-identity", rest]
            continue
        if not head.isdigit():
            refuse(f"--bus-fault {s!r}: SAMPLE must be a whole number of samples, got {head!r}")
        cmd = rest.split()[0] if rest.split() else ""
        if cmd not in BUS_COMMANDS:
            refuse(f"--bus-fault {s!r}: unknown command {cmd!r} (expected one of {', '.join(BUS_COMMANDS)})")
        args += ["--at", f"{head}:{rest}"]
    return args


def make_veth() -> None:
    """The veth pair in this (private) namespace; kept if it is there already."""
    if subprocess.run(["ip", "link", "show", MASTER_IF], capture_output=True).returncode == 0:
        return
    for cmd in (["ip", "link", "add", MASTER_IF, "type", "veth", "peer", "name", BUS_IF],
                ["ip", "link", "set", MASTER_IF, "up"], ["ip", "link", "set", BUS_IF, "up"]):
        r = subprocess.run(cmd, capture_output=True, text=True)
        if r.returncode != 0:
            refuse(f"cannot make the veth pair ({' '.join(cmd)}: {r.stderr.strip() or r.returncode}); "
                   "this needs CAP_NET_ADMIN in the run's namespace (root, or a user namespace)")


def hardware_path(hardware) -> str:
    p = Path(hardware or DEFAULT_HARDWARE)
    if not p.is_absolute():
        p = REPO / p
    if not p.is_file():
        refuse(f"--hardware {hardware}: no such file")
    return str(p)


def check_run(mode: str, transport: str, hosts) -> None:
    if mode != "realtime":
        refuse(f"--mode {mode}: a real robot cannot wait for the pipeline (the bus cycle is the clock); "
               "use --mode realtime")
    if transport != "udpm":
        refuse(f"--transport {transport}: the EtherCAT bridge is a process on the bus (udpm only)")
    if hosts:
        refuse("--two-hosts: not with the emulated bus (the bridge and the bus share this namespace)")
    if os.environ.get("REFLEX_IN_NETNS") != "1":
        refuse("not inside a private network namespace (the run makes a veth pair there)")


def emulator_spec(exe: str, scen: Path, hardware: str, sets, bus_args, imu_delay_ms: int = 0) -> ProcSpec:
    args = ["--config", hardware, "--interface", BUS_IF, "--scenario", str(scen), "--imu-delay-ms", str(imu_delay_ms)]
    for s in sets:
        args += ["--set", s]
    return ProcSpec("emu", exe, args + list(bus_args), ready="delay:0.3")


# sim.profile=bench's IMU transport delay (services/robot/scenario.cpp, apply_bench_profile); the
# emulator refuses a run where this differs from what it resolved (--imu-delay-ms)
BENCH_PROFILE_IMU_DELAY_MS = 3


def world_imu_delay_ms(scen: Path, sets=()) -> int:
    """The world's IMU transport delay [ms] (sim.imu.delay_ms, the bench profile's by default): the
    emulated board has it, and the bridge must be told the same (hardware imu.delay_ms), as it is
    told the measured delay of the real board."""
    import yaml

    try:
        doc = yaml.safe_load(Path(scen).read_text()) or {}
    except Exception:  # noqa: BLE001 - the bridge and the emulator report a bad file themselves
        doc = {}
    sim = doc.get("sim") if isinstance(doc.get("sim"), dict) else {}
    profile = sim.get("profile", "ideal")
    imu = sim.get("imu") if isinstance(sim.get("imu"), dict) else {}
    delay = imu.get("delay_ms")
    for s in sets:
        k, _, v = str(s).partition("=")
        if k == "sim.profile":
            profile = v.strip()
        elif k == "sim.imu.delay_ms":
            delay = v.strip()
    if delay is None:
        delay = BENCH_PROFILE_IMU_DELAY_MS if profile == "bench" else 0
    try:
        return int(float(delay))
    except ValueError:
        return 0


def bridge_args(hardware: str, imu_delay_ms: int = 0) -> list[str]:
    return ["--backend", "ethercat", "--hardware", hardware, "--set", f"hardware.bus.interface={MASTER_IF}",
            "--set", f"hardware.imu.delay_ms={imu_delay_ms}"]


def prioritise(specs, prio: int | None, ladder) -> None:
    """The emulator above the pipeline (chrt -f), not pinned to the pipeline's CPU."""
    import shutil

    if not prio:
        return
    chrt = shutil.which("chrt")
    for sp in specs:
        if sp.name == "emu" and chrt:
            p = min(99, prio + len(ladder) - 1 + EMU_PRIORITY_ABOVE)
            sp.args = ["-f", str(p), sp.command] + list(sp.args)
            sp.command = chrt
