"""A dry run of a cell file: its robot link, talking its real protocol on 127.0.0.1 to pegtube's
peer of the controller (:mod:`pegtube.sim.peers`), which drives the simulated cell with the cell's
parts; with ``[ft]``, an emulated sensor box streams the cell's force.

``pegtube insert --config cell.toml --dry-run`` runs it. The link is the real one, opened by
:func:`pegtube.robots.cellfile.open_robot` exactly as for a robot; only its addresses and its
cycle are the simulated cell's. The peers wait for pegtube (lock-step): a dry run rehearses the
protocol, not the timing. With an ``[ft]`` box, which streams on the wall clock, the cell, its
controller and the box run on the wall clock in a process of their own (``python -m
pegtube.sim.serve``, as a real controller and box are devices of their own): in pegtube's process,
their threads, the physics and the sensor client shared one GIL, and the loop was late and the
force a cycle old at random. ``python -m pegtube.sim.serve`` plays the controller on its own clock
for any cell file.
"""

from __future__ import annotations

import contextlib
import json
import math
import socket
import tempfile
from collections.abc import Callable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Any

from pegtube.errors import PegtubeError
from pegtube.sim.scene import DRY_RUN_OFFSET_MM, DRY_RUN_START_Z_MM

if TYPE_CHECKING:
    from pegtube.control.robot import Robot
    from pegtube.robots.cellfile import CellFile


@contextlib.contextmanager
def open_dry_run(cell: CellFile, offset_mm: tuple[float, float] = DRY_RUN_OFFSET_MM,
                 seed: int = 0, peer_rt_priority: int = 0) -> Iterator[Robot]:
    """The cell's link, connected to its controller's peer driving the simulated cell; closed on exit.

    The peg starts ``offset_mm`` from the tube axis, 3 mm above the tube top at z = 0. The robot
    yielded carries ``dry_run_truth``: a function that gives, once the block has exited, the
    simulator's truth (``truly_inserted``, ``peak_true_force_n``) for the report. With ``[ft]`` the
    peers run in a process of their own (at SCHED_FIFO ``peer_rt_priority`` if not 0).

    Raises:
        PegtubeError: a ``surface_z_mm`` other than 0 (the simulated tube's top is at z = 0).
    """
    from pegtube.robots.cellfile import open_robot
    from pegtube.robots.kuka_rsi import RsiConfig
    from pegtube.robots.ur_rtde import RtdeConfig
    from pegtube.sim import SimCell
    from pegtube.sim.peers import Ros2CellNode, RsiControllerEmulator, RtdeControllerEmulator

    if cell.insertion.surface_z_mm not in (None, 0.0):
        raise PegtubeError("--dry-run simulates a tube whose top is at z = 0: give surface_z_mm = 0 "
                           "or touch_off = true")
    if cell.ft is not None:
        with _served(cell, offset_mm, seed, peer_rt_priority) as robot:
            yield robot
        return
    sim = SimCell(cell.peg, cell.tube, (offset_mm[0], offset_mm[1], DRY_RUN_START_Z_MM), seed=seed)
    with contextlib.ExitStack() as stack:  # the peers stop after the link has closed
        link: Any = cell.robot
        before_connect: Callable[[Any], None] | None = None
        if isinstance(link, RsiConfig):
            rsi = link = replace(link, bind_host="127.0.0.1", bind_port=0, controller_host=None,
                                 period_s=sim.period_s)

            def rsi_on(robot: Any) -> None:  # the KRC starts sending to the bound link
                peer = RsiControllerEmulator(sim, robot.address, rsi.vertical_abc_deg, mode=rsi.mode,
                                             sentype=rsi.sentype, send_ft=rsi.force_tag is not None,
                                             realtime=False).start()
                stack.callback(peer.stop)

            before_connect = rsi_on
        elif isinstance(link, RtdeConfig):
            rtde = RtdeControllerEmulator(sim, link.vertical_rotvec, lockstep=True).start()
            stack.callback(rtde.stop)
            link = replace(link, host="127.0.0.1", port=rtde.address[1], frequency_hz=1.0 / sim.period_s)
        else:
            link = replace(link, rate_hz=1.0 / sim.period_s)
            node = Ros2CellNode(sim, link).start()
            stack.callback(node.stop)
        with open_robot(replace(cell, robot=link), simulated_time=True,
                        before_connect=before_connect) as robot:
            robot.dry_run_truth = lambda: _truth(cell, sim.tcp_in_tube_mm(),  # type: ignore[attr-defined]
                                                 sim.peak_true_force_n)
            yield robot


def _truth(cell: CellFile, tcp_mm: Any, peak_n: float) -> dict[str, Any]:
    x, y, z = (float(v) for v in tcp_mm)
    return {"dry_run_truly_inserted": bool(z < -0.5 * cell.insertion.insert_depth_mm
                                            and math.hypot(x, y) < cell.tube.inner_radius_mm),
            "peak_true_force_n": float(peak_n)}


def _free_port(kind: int) -> int:
    with socket.socket(socket.AF_INET, kind) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def served_cell_toml(cell: CellFile) -> tuple[CellFile, str]:
    """The cell with its link and box on free loopback ports, and the cell file for the peers."""
    from pegtube.config_schema import to_mapping, to_toml
    from pegtube.robots.kuka_rsi import RsiConfig
    from pegtube.sim.cell import CONTROL_PERIOD_S

    assert cell.ft is not None
    link: Any = cell.robot
    if isinstance(link, RsiConfig):
        link = replace(link, bind_host="127.0.0.1", bind_port=_free_port(socket.SOCK_DGRAM),
                       controller_host=None, period_s=CONTROL_PERIOD_S)
    else:  # the simulated cell's cycle
        link = replace(link, host="127.0.0.1", port=_free_port(socket.SOCK_STREAM),
                       frequency_hz=1.0 / CONTROL_PERIOD_S)
    ft = replace(cell.ft, host="127.0.0.1", port=_free_port(socket.SOCK_DGRAM),
                 http_port=_free_port(socket.SOCK_STREAM))
    t = cell.tube
    parts: dict[str, Any] = {"peg_radius_mm": cell.peg.radius_mm, "peg_chamfer_mm": cell.peg.chamfer_mm,
                             "peg_chamfer_angle_deg": cell.peg.chamfer_angle_deg,
                             "inner_radius_mm": t.inner_radius_mm,
                             "tube_height_mm": t.height_mm, "chamfer_mm": t.chamfer_mm,
                             "chamfer_angle_deg": t.chamfer_angle_deg}
    if t.outer_radius_mm is None or math.isinf(t.outer_radius_mm):
        parts["plate"] = True
    else:
        parts["outer_radius_mm"] = t.outer_radius_mm
    tables = {"robot": {"kind": cell.kind, **to_mapping(link, changed_only=True)}, "parts": parts,
              "search": {"surface_z_mm": 0.0, "insert_depth_mm": cell.insertion.insert_depth_mm},
              "ft": to_mapping(ft, changed_only=True)}
    return replace(cell, robot=link, ft=ft), to_toml(tables)


@contextlib.contextmanager
def _served(cell: CellFile, offset_mm: tuple[float, float], seed: int,
            peer_rt_priority: int) -> Iterator[Robot]:
    """The dry run with the peers in ``python -m pegtube.sim.serve`` (see the module's doc)."""
    from pegtube.robots.cellfile import open_robot
    from pegtube.sim.serve import served_peer

    served, toml = served_cell_toml(cell)
    truth: dict[str, Any] = {}
    with tempfile.TemporaryDirectory(prefix="pegtube-dry-run-") as tmp:
        path = Path(tmp, "cell.toml")
        path.write_text(toml)
        with served_peer(path, tmp, seed=seed, offset_mm=offset_mm, rt_priority=peer_rt_priority,
                         max_seconds=600.0) as peer:
            with open_robot(served, before_connect=lambda _robot: peer.switch_on()) as robot:
                robot.dry_run_truth = lambda: truth  # type: ignore[attr-defined]
                yield robot
        if peer.report.exists():  # written as the peer stopped
            rep = json.loads(peer.report.read_text())
            truth.update(_truth(cell, rep["tcp_in_tube_mm"], rep["peak_true_force_n"]))
            if rep.get("error"):
                truth["dry_run_controller_error"] = rep["error"]
        elif (err := Path(tmp, "peer.err").read_text().strip()):
            truth["dry_run_controller_error"] = err.splitlines()[-1]
