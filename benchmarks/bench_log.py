"""What an episode log costs: the loop's side (one record handed to the writer) and the writer's
throughput (cycles per second it encodes into MCAP), so you can tell whether it keeps up with
your robot's rate (a record it has no room for is dropped and counted, never waited for).

Run: .venv/bin/python benchmarks/bench_log.py
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from pegtube._machine import machine_line
from pegtube.control.robot import ToolPose
from pegtube.logs import EpisodeLog
from pegtube.logs.writer import Translator, _Out


def main() -> None:
    print(machine_line())
    p = ToolPose(1.0, 2.0, 3.0, 7.5, 45.0)
    w = np.arange(6.0)
    with tempfile.TemporaryDirectory() as d:
        # the loop's side: a running writer, a record every 2 ms or so (a UR e-Series runs at 500 Hz)
        log = EpisodeLog(Path(d) / "loop.mcap", 9.42, lossless=False)
        cost = []
        for k in range(2500):
            t0 = time.perf_counter()
            log.cycle(k * 0.002, p, p, w, w, w, "rotate")
            cost.append(time.perf_counter() - t0)
            time.sleep(0.002)
        t0 = time.perf_counter()
        for k in range(2000):  # back to back: the call itself, caches warm
            log.cycle(k * 0.002, p, p, w, w, w, "rotate")
        hot = (time.perf_counter() - t0) / 2000 * 1e6
        summary = log.close()
        c = np.array(cost) * 1e6
        print(f"loop side, 2500 cycles at about 500 Hz: median {np.median(c):.1f} us, p99 "
              f"{np.percentile(c, 99):.1f} us, max {c.max():.0f} us per cycle (each after a sleep: cold "
              f"caches); back to back {hot:.1f} us; writer: {summary}")
        # the writer's side, alone: how many cycles per second it encodes
        out = _Out(str(Path(d) / "writer.mcap"), None)
        tr = Translator(out, 9.42, "base_link", "tcp")
        v = (0.0, *[0.1] * 28, 3.0)
        n = 5000
        t0 = time.perf_counter()
        for k in range(n):
            tr.cycle((k * 0.002, *v[1:]))
        dt = time.perf_counter() - t0
        out.finish()
        print(f"writer, one core: {n / dt:.0f} cycles/s ({dt / n * 1e6:.0f} us per cycle, 8 messages each; "
              f"{100 * 500 * dt / n:.0f} % of a core at 500 Hz, {100 * 83.3 * dt / n:.0f} % at 83 Hz)")


if __name__ == "__main__":
    main()
