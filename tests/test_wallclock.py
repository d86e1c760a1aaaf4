"""Full episodes against controllers on their own clock, each side in a fresh process.

``pegtube insert --config cell.toml`` runs against ``python -m pegtube.sim.serve`` (the simulated
cell behind the link's real protocol, on the wall clock: a KRC counting late RSI answers against
its Timeout, a UR servo script with its watchdog, a ROS 2 driver publishing on its timer), with two
CPU-bound processes running beside both on this 2-core machine. Every peer in the other tests waits
for pegtube; these do not, so they show what a late loop costs: no command may come more than two
periods after the one before (unless the simulated controller itself sent that late), and no
controller may break off.
"""

import itertools
import os
from pathlib import Path

import pytest

from pegtube.control.realtime import LATE_PERIODS
from pegtube.sim.wallclock import run_wallclock, unexplained_gaps

# one worker runs every test that keeps a wall clock, one after another (make test: --dist loadgroup)
pytestmark = pytest.mark.xdist_group("realtime")

PARTS = """
[parts]
peg_radius_mm = 9.42
inner_radius_mm = 9.70
outer_radius_mm = 12.65

[search]
tilt_deg = 7.5
surface_z_mm = 0.0
preset = "fast"
"""
ROBOT = {
    "kuka-rsi": '[robot]\nkind = "kuka-rsi"\nbind_host = "127.0.0.1"\nbind_port = {port}\n',
    "ur-rtde": ('[robot]\nkind = "ur-rtde"\nhost = "127.0.0.1"\nport = {port}\n'
                'frequency_hz = 83.333333333333\n'),
    "ros2": '[robot]\nkind = "ros2"\nrate_hz = 83.333333333333\n',
}


#: each run of a test takes the next ports (a run again after a disturbed one must not meet the
#: last one's sockets)
_RUNS = itertools.count()


@pytest.mark.slow
@pytest.mark.host_clock
@pytest.mark.parametrize("link", list(ROBOT))
def test_a_full_episode_against_a_controller_on_its_own_clock_with_two_cpu_hogs(link, tmp_path,
                                                                                record_property):
    """The episode is judged by every check below. The controller is simulated on this
    computer: when the hypervisor takes a vCPU it stalls with it (up to 0.94 s physics cycles
    seen, and the link's own tracking check stops the episode, rightly), so a failure while the
    host took a vCPU is run again (``host_clock``, tests/conftest.py)."""
    cell = tmp_path / "cell.toml"
    cell.write_text(ROBOT[link].format(port=49500 + (os.getpid() + 7 * next(_RUNS)) % 400) + PARTS)
    env = {"ROS_DOMAIN_ID": str(100 + os.getpid() % 100), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "ROS_LOG_DIR": str(tmp_path / "roslog")}
    # the KUKA link also with an empty numba cache: the first run after an install compiles.
    # The controller at real-time priority, as a real one has a real-time OS, and pegtube at its
    # default (--rt-priority 50), against two CPU-bound processes on two cores from the moment
    # pegtube connects (its start-up beside them, 24-40 s, is not the loop; benchmarks/loop_gaps.py
    # runs them from the start, on the paper's procedure); the fast preset: the quickest moves and
    # the shortest holds, in a third of the paper's robot time.
    # The UR link with an episode log: the loop's bound below holds with logging on (docs/logs.md)
    log = tmp_path / "episode.mcap"
    r = run_wallclock(cell, hogs=2, hogs_from="connect", cold_cache=link == "kuka-rsi", env=env,
                      workdir=Path(tmp_path),
                      peer_rt_priority=50, insert_args=("--log", str(log)) if link == "ur-rtde" else ())
    ins, peer = r["insert"], r["peer"]
    assert ins, r["stderr"]
    assert {"send_late", "worst_send_late_s", "max_step_s"} <= peer.keys(), peer
    loop = ins["loop"]
    periods = loop["max_gap_s"] / loop["period_s"]
    stolen = r["stolen"].total_s()
    unexplained = unexplained_gaps(r)
    record_property("loop", f"{link}: {loop['cycles']} commands of "
                            f"{1e3 * loop['period_s']:.1f} ms, "
                            f"gap max {periods:.2f} periods (in {loop['worst_gap_phase']}), "
                            f"{loop['late_cycles']} over {LATE_PERIODS:g}, {len(unexplained)} of them "
                            f"unexplained; own work max {1e3 * loop['max_work_s']:.1f} ms; the controller "
                            f"sent late {peer['send_late']} times (worst "
                            f"{1e3 * peer['worst_send_late_s']:.1f} ms, longest physics cycle "
                            f"{1e3 * peer['max_step_s']:.1f} ms); the host took "
                            + (" and ".join(f"{v:.2f}" for v in stolen) + " s of the vCPUs" if stolen
                               else "no time it reports"))
    assert ins["success"] and ins["evidence"]["proven"], ins["outcome"]
    assert peer["truly_inserted"] and peer["error"] is None, peer
    # No gap over two periods that the loop made. The simulated controller computes the cell's
    # physics between its sends on this computer, and a contact-heavy cycle can take longer than
    # the period (in one run beside three CPU hogs: a send 22 ms late, a 2.9-period gap); and the
    # hypervisor can deschedule a vCPU (on CI one ROS 2 gap of 112 ms, own work 0.9 ms, the
    # controller's sends at most 10 ms late). A real controller has a CPU of its own. So each gap
    # over two periods must be explained by the controller's late sends in it or the time the
    # host took from the vCPUs then, and the loop's own work must stay within a period.
    assert len(loop["late_gaps"]) == loop["late_cycles"], loop  # every late gap is listed
    assert not unexplained, (
        f"{len(unexplained)} late gap(s) neither the controller nor the host explains: {unexplained}; "
        f"longest GC pause {1e3 * loop['gc_max_s']:.1f} ms ({loop['gc_collections']} collections), "
        f"own work max {1e3 * loop['max_work_s']:.1f} ms (in {loop['worst_work_phase']}), controller "
        f"late sends {peer.get('late_sends', [])[:10]}, host stolen {stolen} s")
    assert loop["max_work_s"] < loop["period_s"], loop
    if link == "kuka-rsi":
        assert not peer["broke_off"] and peer["late"] < 100, peer
    if link == "ur-rtde":
        assert peer["watchdog_stops"] == 0 and peer["script_state"] == "servoing", peer
        pytest.importorskip("rosbags")
        from rosbags.highlevel import AnyReader

        with AnyReader([log]) as reader:  # every command logged, none dropped
            counts = {c.topic: c.msgcount for c in reader.connections}
        assert counts["/pegtube/target_pose"] == loop["cycles"] and not counts["/pegtube/log"], counts
    assert "connecting to the" in r["stdout"] and "prepared:" in r["stdout"]
    prepared = next(line for line in r["stdout"].splitlines() if "prepared:" in line)
    # the off-loop worker found every kernel in the cache: on an empty one pegtube compiled them
    # once, before starting it (both compiling at once cost twice the CPU, 24 s on 2 cores)
    assert "worker ready in" in prepared and "(kernels from the cache)" in prepared, prepared
    assert ("compiled here: numba's cache was empty" in prepared) == (link == "kuka-rsi"), prepared
