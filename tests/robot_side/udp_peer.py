"""The robot for tests/test_lcm_udp.py, in a process of its own on a ``udpm://`` bus: the memq
tests' RobotPeer (500 Hz leg data and state estimate, every command recorded), plus its own
receive loop, and triggers timed from the first command. Writes what it saw as JSON on exit.

    python udp_peer.py URL OUT.json SECONDS [--pitch-jump-after S] [--silent-after S]
"""

import argparse
import json
import sys
import threading
import time
from pathlib import Path

import lcm

sys.path.insert(0, str(Path(__file__).parents[1]))
from test_lcm_bridge import RobotPeer  # noqa: E402

from arrl.deploy import DeployController, load_export  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("url")
    parser.add_argument("export")
    parser.add_argument("out")
    parser.add_argument("seconds", type=float)
    parser.add_argument("--pitch-jump-after", type=float)
    parser.add_argument("--silent-after", type=float)
    args = parser.parse_args()
    export = load_export(args.export)
    lc = lcm.LCM(args.url)
    peer = RobotPeer(lc, DeployController(export.spec, export.policy).walker.stance_targets())
    running = True

    def receive():
        while running:
            lc.handle_timeout(5)

    thread = threading.Thread(target=receive, daemon=True)
    thread.start()
    peer.start()
    print("ready", flush=True)
    end, trigger = time.monotonic() + args.seconds, {}
    while time.monotonic() < end:
        time.sleep(0.001)
        if not peer.commands:
            continue
        since = time.monotonic() - peer.commands[0][0]
        if args.pitch_jump_after is not None and "pitch" not in trigger and since >= args.pitch_jump_after:
            peer.pitch, trigger["pitch"] = 1.27 + 0.7, time.monotonic()
        if args.silent_after is not None and "silent" not in trigger and since >= args.silent_after:
            peer.silent, trigger["silent"] = True, time.monotonic()
    running = False
    peer.stop()
    thread.join(timeout=1)
    commands = [{"t": t, "q_des": list(m.q_des), "kp": list(m.kp_joint), "kd": list(m.kd_joint),
                 "tau_ff": list(m.tau_ff), "qd_des": list(m.qd_des), "q": list(q), "qd": list(qd)}
                for t, m, q, qd in peer.commands]
    Path(args.out).write_text(json.dumps({"commands": commands, "trigger": trigger,
                                          "last_published": max((t for t, _, _ in peer.published), default=None)}))


if __name__ == "__main__":
    main()
