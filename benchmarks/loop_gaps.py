"""The control loop against controllers on their own clock: the gaps between commands, per link.

Each row is one full Fig. 5 episode: ``pegtube insert --config cell.toml`` in a fresh process
against ``python -m pegtube.sim.serve`` (the simulated cell behind the link's real protocol, on the
wall clock, applying the controller's rule for late answers), optionally with CPU-bound processes
beside them and an empty numba cache (the first run after an install). The controller runs at
normal priority unless --peer-rt-priority is given (a real one has a real-time OS).

Run: .venv/bin/python benchmarks/loop_gaps.py [--links kuka-rsi ur-rtde ros2] [--hogs 0 2] [--cold]
"""

from __future__ import annotations

import argparse
import os
import tempfile
from pathlib import Path

from pegtube._machine import machine_line
from pegtube.sim.wallclock import run_wallclock, unexplained_gaps

PARTS = """
[parts]
peg_radius_mm = 9.42
inner_radius_mm = 9.70
outer_radius_mm = 12.65

[search]
tilt_deg = 7.5
surface_z_mm = 0.0
"""
ROBOTS = {
    "kuka-rsi": '[robot]\nkind = "kuka-rsi"\nbind_host = "127.0.0.1"\nbind_port = {port}\n',
    "ur-rtde": ('[robot]\nkind = "ur-rtde"\nhost = "127.0.0.1"\nport = {port}\n'
                'frequency_hz = 83.33333333333333\n'),
    "ros2": '[robot]\nkind = "ros2"\nrate_hz = 83.33333333333333\n',
}


def cell_file(folder: Path, link: str, port: int) -> Path:
    """A cell file for ``link`` on 127.0.0.1 with the paper's Fig. 5 parts."""
    f = folder / f"{link}.toml"
    f.write_text(ROBOTS[link].format(port=port) + PARTS)
    return f


def ros_env(folder: Path) -> dict[str, str]:
    return {"ROS_DOMAIN_ID": str(40 + os.getpid() % 50), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
            "ROS_LOG_DIR": str(folder / "roslog")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--links", nargs="+", default=list(ROBOTS), choices=list(ROBOTS))
    ap.add_argument("--hogs", nargs="+", type=int, default=[0, 2], help="CPU-bound processes beside")
    ap.add_argument("--cold", action="store_true", help="also with an empty numba cache")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--peer-rt-priority", type=int, default=0,
                    help="the controller's SCHED_FIFO priority (0: normal)")
    ap.add_argument("--rt-priority", type=int, default=None,
                    help="pegtube insert --rt-priority (default: its own, 50; 0: normal priority)")
    a = ap.parse_args()
    print(machine_line())
    print("link      hogs cache  outcome   gap max  p99  (periods of 12 ms)  >2 periods (unexplained)  "
          "own work max   controller saw; the host took (steal); pegtube's start-up")
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        for link in a.links:
            cell = cell_file(folder, link, 49400 + len(link))
            for hogs in a.hogs:
                for cold in ([False, True] if a.cold else [False]):
                    for _ in range(a.repeat):
                        r = run_wallclock(cell, hogs=hogs, cold_cache=cold, env=ros_env(folder),
                                          peer_rt_priority=a.peer_rt_priority,
                                          rt_priority=a.rt_priority, workdir=folder)
                        ins, peer, loop = r["insert"], r["peer"], r["insert"].get("loop") or {}
                        if not loop:
                            print(f"{link:9s} {hogs:4d} {'cold' if cold else 'warm':5s}  no result: "
                                  f"{r['stderr'].strip().splitlines()[-1:]}")
                            continue
                        p = loop["period_s"]
                        if link == "kuka-rsi":
                            saw = (f"{peer.get('late', '?')} late answers (answer delay max "
                                   f"{1e3 * peer.get('answer_delay_max_s', 0):.1f} ms), broke off: "
                                   f"{peer.get('broke_off')}")
                        elif link == "ur-rtde":
                            gap = 1e3 * peer.get("max_input_gap_s", float("nan"))
                            stops = peer.get("watchdog_stops")
                            saw = f"longest set-point gap {gap:.0f} ms, watchdog stops {stops}"
                        else:
                            saw = "(a driver publishes regardless)"
                        saw += (f"; its own sends late > 3 ms: {peer.get('send_late')}, worst "
                                f"{1e3 * peer.get('worst_send_late_s', 0):.1f} ms")
                        stolen = r["stolen"].total_s()
                        saw += "; stolen " + (" + ".join(f"{v:.2f}" for v in stolen) + " s"
                                              if stolen else "n/a")
                        prep = next((x.split("prepared:", 1)[1].strip() for x in r["stdout"].splitlines()
                                     if "prepared:" in x), "?")
                        saw += f"; prepared: {prep}"
                        ok = "inserted" if ins.get("success") else (ins.get("fault") or "failed")
                        print(f"{link:9s} {hogs:4d} {'cold' if cold else 'warm':5s}  {ok:9s} "
                              f"{1e3 * loop['max_gap_s']:5.1f} {1e3 * loop['p99_gap_s']:5.1f} ms "
                              f"({loop['max_gap_s'] / p:4.2f} / {loop['p99_gap_s'] / p:4.2f})     "
                              f"{loop['late_cycles']:5d} ({len(unexplained_gaps(r)):d})    "
                              f"{1e3 * loop['max_work_s']:5.1f} ms "
                              f"({loop['worst_work_phase']})  {saw}", flush=True)


if __name__ == "__main__":
    main()
