"""A dry run of a cell file: its robot link, talking its real protocol on 127.0.0.1 to pegtube's
peer of the controller (:mod:`pegtube.sim.peers`), which drives the simulated cell with the cell's
parts; with ``[ft]``, an emulated sensor box streams the cell's force.

``pegtube insert --config cell.toml --dry-run`` runs it. The link is the real one, opened by
:func:`pegtube.robots.cellfile.open_robot` exactly as for a robot; only its addresses and its
cycle are the simulated cell's. The peers wait for pegtube (lock-step): a dry run rehearses the
protocol, not the timing, unless an ``[ft]`` box streams on the wall clock (then the controller's
peer keeps the wall clock too). ``python -m pegtube.sim.serve`` plays the controller on its own
clock instead.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from dataclasses import replace
from typing import TYPE_CHECKING, Any

from pegtube.errors import PegtubeError

if TYPE_CHECKING:
    from pegtube.control.robot import Robot
    from pegtube.robots.cellfile import CellFile

#: the simulated peg's start offset from the tube axis [mm] (the paper's Fig. 5 case)
DRY_RUN_OFFSET_MM = (-7.53, -7.2)
#: and its start height above the tube top [mm]
DRY_RUN_START_Z_MM = 3.0


@contextlib.contextmanager
def open_dry_run(cell: CellFile, offset_mm: tuple[float, float] = DRY_RUN_OFFSET_MM,
                 seed: int = 0) -> Iterator[Robot]:
    """The cell's link, connected to its controller's peer driving the simulated cell; closed on exit.

    The peg starts ``offset_mm`` from the tube axis, 3 mm above the tube top at z = 0. The robot
    yielded carries the simulated cell as ``dry_run_cell`` (its truth, for the report).

    Raises:
        PegtubeError: a ``surface_z_mm`` other than 0 (the simulated tube's top is at z = 0).
    """
    from pegtube.robots.cellfile import open_robot
    from pegtube.robots.kuka_rsi import RsiConfig
    from pegtube.robots.ur_rtde import RtdeConfig
    from pegtube.sim import SimCell
    from pegtube.sim.peers import (
        RdtSensorEmulator,
        Ros2CellNode,
        RsiControllerEmulator,
        RtdeControllerEmulator,
        sim_source,
    )

    if cell.insertion.surface_z_mm not in (None, 0.0):
        raise PegtubeError("--dry-run simulates a tube whose top is at z = 0: give surface_z_mm = 0 "
                           "or touch_off = true")
    sim = SimCell(cell.peg, cell.tube, (offset_mm[0], offset_mm[1], DRY_RUN_START_Z_MM), seed=seed)
    realtime = cell.ft is not None  # a sensor streams on the wall clock: the cell must keep it too
    with contextlib.ExitStack() as stack:  # the peers stop after the link has closed
        ft = cell.ft
        if ft is not None:
            scale = ft.scaling() or (1e6, 1e6)
            emulator = RdtSensorEmulator(sim_source(sim), rate_hz=ft.rate_hz, kind=ft.kind,
                                         counts_per_force=scale[0], counts_per_torque=scale[1],
                                         seed=seed).start()
            stack.callback(emulator.stop)
            ft = replace(ft, host="127.0.0.1", port=emulator.address[1],
                         http_port=emulator.http_port or ft.http_port)
        link: Any = cell.robot
        before_connect: Callable[[Any], None] | None = None
        if isinstance(link, RsiConfig):
            rsi = link = replace(link, bind_host="127.0.0.1", bind_port=0, controller_host=None,
                                 period_s=sim.period_s)

            def rsi_on(robot: Any) -> None:  # the KRC starts sending to the bound link
                peer = RsiControllerEmulator(sim, robot.address, rsi.vertical_abc_deg, mode=rsi.mode,
                                             sentype=rsi.sentype, send_ft=rsi.force_tag is not None,
                                             realtime=realtime).start()
                stack.callback(peer.stop)

            before_connect = rsi_on
        elif isinstance(link, RtdeConfig):
            rtde = RtdeControllerEmulator(sim, link.vertical_rotvec, lockstep=not realtime).start()
            stack.callback(rtde.stop)
            link = replace(link, host="127.0.0.1", port=rtde.address[1], frequency_hz=1.0 / sim.period_s)
        else:
            link = replace(link, rate_hz=1.0 / sim.period_s)
            node = Ros2CellNode(sim, link).start()
            stack.callback(node.stop)
        with open_robot(replace(cell, robot=link, ft=ft), simulated_time=not realtime,
                        before_connect=before_connect) as robot:
            robot.dry_run_cell = sim  # type: ignore[attr-defined]  # the simulator's truth, for the report
            yield robot
