"""Play the controller of a cell file on its own clock: a simulated robot behind the real protocol.

``python -m pegtube.sim.serve --config cell.toml`` builds the simulated cell with the file's parts
and serves the file's link the way the real controller would, in its own process and on the
wall clock: a KUKA KRC sending RSI packets every 12 ms to ``bind_host:bind_port`` and counting
late answers against its ETHERNET Timeout; a UR controller's RTDE server on ``host:port`` running
pegtube's URScript with its watchdog; a ROS 2 driver publishing pose and wrench on its own timer.
With an ``[ft]`` table, an F/T box streams the cell's force on ``host:port`` too. Then run
``pegtube insert --config cell.toml`` (not ``--dry-run``) against it, in another terminal.

RSI starts when the KRL program calls RSI_ON, and from then on a KRC counts every missed answer,
so start pegtube first; here RSI_ON is the line ``start`` on stdin (``--wait-start``), or at once.
At the end (the controller broke off, ``--max-seconds``, or SIGTERM / Ctrl-C) ``--report`` gets
what the controller saw: late answers, whether it broke off, its own send lateness, the true
force at the sensor and where the peg really is.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np


def main(argv: list[str] | None = None) -> int:
    from pegtube.sim.scene import DRY_RUN_OFFSET_MM, DRY_RUN_START_Z_MM

    ap = argparse.ArgumentParser(prog="python -m pegtube.sim.serve", description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--config", required=True, metavar="CELL.toml", help="the cell file to serve")
    ap.add_argument("--offset", type=float, nargs=2, default=DRY_RUN_OFFSET_MM, metavar=("CX", "CY"),
                    help="the simulated peg's start offset from the tube axis [mm]")
    ap.add_argument("--start-z", type=float, default=DRY_RUN_START_Z_MM,
                    help="start height above the tube top [mm]")
    ap.add_argument("--seed", type=int, default=0, help="seed of the simulated cell")
    ap.add_argument("--wait-start", action="store_true",
                    help="RSI: switch RSI on when the line 'start' arrives on stdin (RSI_ON)")
    ap.add_argument("--timeout-packets", type=int, default=100,
                    help="RSI: late answers after which RSI breaks off (the ETHERNET object's Timeout)")
    ap.add_argument("--rt-priority", type=int, default=0,
                    help="run this controller at SCHED_FIFO priority N (a real controller has a real-time "
                         "OS); 0: normal priority")
    ap.add_argument("--max-seconds", type=float, default=300.0, help="stop after this long")
    ap.add_argument("--report", metavar="FILE.json", help="write what the controller saw at the end")
    a = ap.parse_args(argv)

    from pegtube.errors import PegtubeError
    from pegtube.robots.cellfile import load_cell
    from pegtube.robots.kuka_rsi import RsiConfig
    from pegtube.robots.ur_rtde import RtdeConfig
    from pegtube.sim import SimCell

    try:
        cell = load_cell(a.config)
        if cell.insertion.surface_z_mm not in (None, 0.0):
            raise PegtubeError("the simulated tube's top is at z = 0: give surface_z_mm = 0 or "
                               "touch_off = true")
    except PegtubeError as exc:
        print(f"pegtube.sim.serve: {exc}", file=sys.stderr)
        return 2
    from pegtube.control.realtime import set_realtime_priority

    prio = set_realtime_priority(a.rt_priority, reset_on_fork=False)  # its threads are the controller
    # its threads (the clock, the executor, the protocol's) hand the interpreter lock on within
    # 0.5 ms, not Python's 5 ms: a controller's parts do not wait for each other for a cycle
    sys.setswitchinterval(0.0005)
    sim = SimCell(cell.peg, cell.tube, (a.offset[0], a.offset[1], a.start_z), seed=a.seed)
    peer: Any = None
    emulator: Any = None
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    report: dict[str, Any] = {"kind": cell.kind, "priority": prio}
    try:
        if cell.ft is not None:
            from pegtube.sim.peers import RdtSensorEmulator, sim_source

            ft = cell.ft
            scale = ft.scaling() or (1e6, 1e6)
            emulator = RdtSensorEmulator(sim_source(sim), host=ft.host, port=ft.port, rate_hz=ft.rate_hz,
                                         kind=ft.kind, counts_per_force=scale[0],
                                         counts_per_torque=scale[1], seed=a.seed,
                                         http_port=ft.http_port).start()
        link = cell.robot
        if isinstance(link, RsiConfig):
            from pegtube.sim.peers import RsiControllerEmulator

            peer = RsiControllerEmulator(sim, (link.bind_host, link.bind_port), link.vertical_abc_deg,
                                         mode=link.mode, sentype=link.sentype, realtime=True,
                                         send_ft=link.force_tag is not None,
                                         timeout_packets=a.timeout_packets)
            print(f"kuka-rsi controller ready ({prio}): RSI will send to {link.bind_host}:{link.bind_port}"
                  + (" after 'start' on stdin" if a.wait_start else ""), flush=True)
            if a.wait_start and sys.stdin.readline().strip() != "start":
                return 0
            peer.start()
        elif isinstance(link, RtdeConfig):
            from pegtube.sim.peers import RtdeControllerEmulator

            peer = RtdeControllerEmulator(sim, link.vertical_rotvec, host=link.host, port=link.port).start()
            print(f"ur-rtde controller ready ({prio}): RTDE on {link.host}:{link.port}", flush=True)
        else:
            from pegtube.sim.peers import Ros2CellNode

            peer = Ros2CellNode(sim, link, lockstep=False).start(a.max_seconds)
            print(f"ros2 driver ready ({prio}): {link.pose_topic}, {link.wrench_topic}", flush=True)
        t_end = time.monotonic() + a.max_seconds
        while not stop.is_set() and time.monotonic() < t_end:
            if getattr(peer, "error", None) is not None:
                break
            thread = getattr(peer, "_thread", None)
            if thread is not None and not thread.is_alive():
                break
            stop.wait(0.05)
    except KeyboardInterrupt:
        pass
    finally:
        if peer is not None:
            peer.stop()
        if emulator is not None:
            emulator.stop()
        x, y, z = sim.tcp_in_tube_mm()
        report.update({
            "error": None if getattr(peer, "error", None) is None else str(peer.error),
            "robot_time_s": sim.time_s(),
            "peak_true_force_n": sim.peak_true_force_n,
            "truly_inserted": bool(z < -0.5 * cell.insertion.insert_depth_mm
                                   and math.hypot(x, y) < cell.tube.inner_radius_mm),
            "tcp_in_tube_mm": [float(v) for v in (x, y, z)],
        })
        if peer is not None:
            report.update(peer.clock.report())  # how late the controller itself was, and why
        if cell.kind == "kuka-rsi" and peer is not None:
            d = np.asarray(peer.answer_delays_s) if peer.answer_delays_s else np.zeros(1)
            report.update({"packets": peer.packets, "late": peer.delay, "broke_off": peer.error is not None,
                           "answer_delay_max_s": float(d.max()),
                           "answer_delay_p99_s": float(np.percentile(d, 99))})
        elif cell.kind == "ur-rtde" and peer is not None:
            report.update({"packages": peer.packages, "script_state": peer.script_state,
                           "watchdog_stops": int(peer.script_state == "stopped"),
                           "max_input_gap_s": getattr(peer, "max_input_gap_s", math.nan)})
        if a.report:
            Path(a.report).write_text(json.dumps(report, indent=1))
    return 1 if report.get("error") else 0


class ServedPeer:
    """A running ``python -m pegtube.sim.serve --wait-start`` (see :func:`served_peer`)."""

    def __init__(self, proc: subprocess.Popen[str], report: Path) -> None:
        self.proc, self.report = proc, report

    def switch_on(self) -> None:
        """RSI_ON: the KRC starts sending (the other links ignore it)."""
        assert self.proc.stdin is not None
        self.proc.stdin.write("start\n")
        self.proc.stdin.flush()


@contextlib.contextmanager
def served_peer(cell_toml: str | Path, workdir: str | Path, *, seed: int = 0,
                offset_mm: tuple[float, float] = (-7.53, -7.2), rt_priority: int = 0,
                max_seconds: float = 300.0, env: dict[str, str] | None = None,
                ready_within_s: float = 60.0) -> Iterator[ServedPeer]:
    """The cell file's controller, served in a process of its own, ready; stopped on exit (its
    report, ``workdir/peer.json``, is then written). Its output goes to files in ``workdir``: a
    pipe nobody reads would stall it once full.

    Raises:
        PegtubeError: it ended, or was not ready in time, before saying it was ready.
    """
    from pegtube.errors import PegtubeError

    wd = Path(workdir)
    report, out, err = wd / "peer.json", wd / "peer.out", wd / "peer.err"
    cmd = [sys.executable, "-m", "pegtube.sim.serve", "--config", str(cell_toml), "--wait-start",
           "--report", str(report), "--max-seconds", str(max_seconds), "--seed", str(seed),
           "--offset", str(offset_mm[0]), str(offset_mm[1]), "--rt-priority", str(rt_priority)]
    with open(out, "w") as fo, open(err, "w") as fe:
        proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=fo, stderr=fe, text=True, env=env)
    try:
        deadline = time.monotonic() + ready_within_s
        while "ready" not in out.read_text():
            if proc.poll() is not None:
                lines = err.read_text().strip().splitlines() or ["(no message)"]
                raise PegtubeError(f"the simulated controller did not start: {lines[-1]}")
            if time.monotonic() > deadline:
                raise PegtubeError(f"the simulated controller was not ready within {ready_within_s:g} s")
            time.sleep(0.02)
        yield ServedPeer(proc, report)
    finally:
        if proc.poll() is None:
            proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(timeout=5)
        if proc.stdin is not None:
            proc.stdin.close()


if __name__ == "__main__":
    sys.exit(main())
