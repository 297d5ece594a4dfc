"""Drives reflex-record on a udpm group (run inside tools/netns-run): publishes a known set of
messages with Python LCM, including a fragmented one, messages with bytes after their encoding and
a non-LCM datagram, stalls the recorder with SIGSTOP in the middle of a burst, stops it with
SIGINT (and publishes once more right after), and prints JSON: what was sent (hex) and the recorder's output.

    record_peer.py RECORDER OUT_LOG [--burst N] [--stall-ms MS] [--rcvbuf BYTES]
"""
import argparse
import json
import os
import signal
import socket
import subprocess
import sys
import time

import lcm

URL = os.environ.get("LCM_DEFAULT_URL", "udpm://239.255.76.67:7667?ttl=0")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("recorder")
    ap.add_argument("out")
    ap.add_argument("--burst", type=int, default=5000)
    ap.add_argument("--stall-ms", type=float, default=300.0)
    ap.add_argument("--rcvbuf", type=int, default=64 << 20)
    a = ap.parse_args()
    rec = subprocess.Popen([a.recorder, "--out", a.out, "--lcm-url", URL, "--rcvbuf", str(a.rcvbuf),
                            "--stats", a.out + ".stats.json"], stderr=subprocess.PIPE, text=True)
    time.sleep(0.3)  # the recorder joins the group
    lc = lcm.LCM(URL)
    sent = []

    def pub(ch, data):
        lc.publish(ch, data)
        sent.append((ch, data.hex()))

    pub("REFLEX_JOINTS", bytes(range(200)) + b"\xA5TRAILER\x00\x01")   # bytes after the encoding
    pub("EMPTY", b"")
    pub("C" * 63, b"x")
    big = bytes((i * 7 + (i >> 9)) & 0xFF for i in range(200_000))        # fragmented by LCM
    pub("REFLEX_BIG", big)
    raw = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    raw.setsockopt(socket.IPPROTO_IP, socket.IP_MULTICAST_TTL, 0)
    host, port = URL.split("//")[1].split("?")[0].split(":")
    raw.sendto(b"not an LCM datagram", (host, int(port)))
    time.sleep(0.05)
    os.kill(rec.pid, signal.SIGSTOP)                 # a stalled recorder: everything waits in the kernel
    t0 = time.monotonic()
    for k in range(a.burst):
        pub(f"REFLEX_CH{k % 7}", k.to_bytes(8, "big") + bytes(40 + k % 100))
    burst_s = time.monotonic() - t0
    time.sleep(max(0.0, a.stall_ms / 1000.0 - burst_s))
    os.kill(rec.pid, signal.SIGCONT)
    pub("REFLEX_LAST", b"last")
    time.sleep(0.2)
    rec.send_signal(signal.SIGINT)
    time.sleep(0.05)
    pub("REFLEX_AFTER_STOP", b"sent as the others stop")  # inside the recorder's 250 ms linger
    _, err = rec.communicate(timeout=20)
    print(json.dumps({"sent": sent, "rc": rec.returncode, "stderr": err, "burst_s": burst_s}))


if __name__ == "__main__":
    sys.exit(main())
