"""An F/T sensor box on 127.0.0.1: RDT over UDP, and (ATI) its ``netftapi2.xml`` over HTTP.

It follows the published format (:mod:`pegtube.sensors.rdt`): one client at a time (the last
start request takes the stream, and its RDT sequence starts at 1 again: each request begins an
output stream, and a bias through pynetft re-sends one), RDT and F/T sequence numbers, a status
word, a configurable rate
and scaling, the bias command (ATI: the current load becomes zero; OnRobot: a toggle), OnRobot's
filter and speed commands. Faults can be injected while it runs (status bits, sequence gaps,
silence, a wrong scale, packets of the wrong size).

The source of the load is a function of time: a constant with noise for tests, or the simulated
cell's wrench at the sensor (``SimCell.wrench_sensor_frame``) for a full episode. It is pegtube's
own reading of the protocol; the ATI client used against it is pynetft, which pegtube did not write.
"""

from __future__ import annotations

import math
import socket
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from typing import Any

import numpy as np

from pegtube.sensors.rdt import (
    CMD_BIAS,
    CMD_SET_FILTER,
    CMD_SET_SPEED,
    CMD_START_BUFFERED,
    CMD_START_REALTIME,
    CMD_STOP,
    FORCE_UNITS,
    TORQUE_UNITS,
    Record,
    parse_request,
)

#: the longest hold-up of the emulator's thread whose records are still sent (see ``_run``) [s]
MAX_BACKLOG_S = 0.25


@dataclass
class EmulatorFaults:
    """Faults to inject, changeable while the emulator runs."""

    status: int = 0  # status word sent with every record
    gap: int = 0  # skip this many RDT sequence numbers once
    silent: bool = False  # stop sending (the box hangs, the cable is pulled)
    scale: float = 1.0  # counts multiplied by this (a wrong calibration)
    wrong_size: bool = False  # send records of 35 bytes
    frozen: bool = False  # repeat the last counts while both sequences go on (a hung DAQ)
    empty: int = 0  # send this many 0-byte datagrams (then records again)


def _xml(cpf: float, cpt: float, fu: int, tu: int) -> str:
    return (f"<?xml version=\"1.0\"?><netft><setcfgsel>0</setcfgsel><cfgcpf>{cpf:g}</cfgcpf>"
            f"<cfgcpt>{cpt:g}</cfgcpt><cfgfu>{fu}</cfgfu><cfgtu>{tu}</cfgtu>"
            f"<scfgfu>{FORCE_UNITS[fu][0]}</scfgfu><scfgtu>{TORQUE_UNITS[tu][0]}</scfgtu>"
            "<setuserfilter>0</setuserfilter><ntpserver></ntpserver><prodname>pegtube RDT emulator"
            "</prodname></netft>")


class RdtSensorEmulator:
    """Serve RDT on ``host:port`` (0: any free port); :meth:`start` / :meth:`stop`.

    Args:
        source: the load at time t [s] in the sensor frame, (Fx..Tz) [N, N m]; default zero.
        rate_hz: records per second.
        counts_per_force, counts_per_torque, force_unit, torque_unit: the box's calibration
            (ATI unit codes: force 2 = N, torque 3 = N m, 4 = N mm).
        noise_n: 1-sigma noise added to the forces (a tenth of it to the torques) [N].
        kind: ``"ati"`` (serves netftapi2.xml, software bias) or ``"onrobot"`` (bias toggle,
            filter and speed commands, no XML).
        seed: the noise's seed.
        http_port: ATI: the port of ``netftapi2.xml`` (0: any free port).
    """

    def __init__(self, source: Callable[[float], np.ndarray] | SimBlockSource | None = None, *,
                 host: str = "127.0.0.1",
                 port: int = 0, rate_hz: float = 1000.0, counts_per_force: float = 1_000_000.0,
                 counts_per_torque: float = 1_000_000.0, force_unit: int = 2, torque_unit: int = 3,
                 noise_n: float = 0.05, kind: str = "ati", seed: int = 0, http_port: int = 0) -> None:
        self.blocks = source if isinstance(source, SimBlockSource) else None
        self.source: Callable[[float], np.ndarray] = (
            (lambda t: np.zeros(6)) if source is None or self.blocks is not None else source)  # type: ignore[assignment]
        self.rate_hz, self.cpf, self.cpt = rate_hz, counts_per_force, counts_per_torque
        self.force_unit, self.torque_unit, self.noise_n, self.kind = force_unit, torque_unit, noise_n, kind
        self.rng = np.random.default_rng(seed)
        self.faults = EmulatorFaults()
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._sock.bind((host, port))
        self._sock.settimeout(0.0005)
        self.address = self._sock.getsockname()
        self.client: tuple[str, int] | None = None
        self.clients_seen: list[tuple[str, int]] = []
        self.sent = 0
        self.bias = np.zeros(6)
        self.bias_on = False
        self.filter_code: int | None = None
        self.speed_code: int | None = None
        self._remaining: int | None = None
        self._rdt = 0
        self._ft = 0
        self._counts: tuple[int, ...] | None = None
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._http: ThreadingHTTPServer | None = None
        self.http_port: int | None = None
        if kind == "ati":
            xml = _xml(counts_per_force, counts_per_torque, force_unit, torque_unit).encode()

            class Handler(BaseHTTPRequestHandler):
                def do_GET(self) -> None:
                    if self.path.split("?")[0] != "/netftapi2.xml":
                        self.send_error(404)
                        return
                    self.send_response(200)
                    self.send_header("Content-Type", "text/xml")
                    self.send_header("Content-Length", str(len(xml)))
                    self.end_headers()
                    self.wfile.write(xml)

                def log_message(self, *args: object) -> None:
                    pass

            self._http = ThreadingHTTPServer((host, http_port), Handler)
            self.http_port = self._http.server_address[1]

    def start(self) -> RdtSensorEmulator:
        self._thread = threading.Thread(target=self._run, name="rdt-sensor", daemon=True)
        self._thread.start()
        if self._http is not None:
            threading.Thread(target=self._http.serve_forever, name="rdt-http", daemon=True).start()
        return self

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
        if self._http is not None:
            self._http.shutdown()
            self._http.server_close()
        self._sock.close()

    def load(self, t: float, w: np.ndarray | None = None) -> np.ndarray:
        """The wrench the box would report now, in its units (bias applied, before counts)."""
        w = np.asarray(self.source(t) if w is None else w, float).copy()
        if self.noise_n:
            w += self.rng.normal(0.0, self.noise_n, 6) * np.array([1, 1, 1, 0.1, 0.1, 0.1])
        w[:3] /= FORCE_UNITS[self.force_unit][1]
        w[3:] /= TORQUE_UNITS[self.torque_unit][1]
        return w - (self.bias if (self.kind == "ati" or self.bias_on) else 0.0)

    def _command(self, data: bytes, addr: tuple[str, int], t: float) -> None:
        req = parse_request(data)
        if req is None:
            return
        cmd, count = req
        if cmd in (CMD_START_REALTIME, CMD_START_BUFFERED):
            self.client = addr  # one client at a time: the latest start request takes the stream
            if addr not in self.clients_seen:
                self.clients_seen.append(addr)
            self._remaining = count or None
            self._rdt = 0  # a new output stream: its first record is number 1
        elif cmd == CMD_STOP and addr == self.client:
            self.client = None
        elif cmd == CMD_BIAS:
            if self.kind == "onrobot":
                self.bias_on = count == 0xFF
            self.bias = self.load(t) + (self.bias if (self.kind == "ati" or self.bias_on) else 0.0)
        elif cmd == CMD_SET_FILTER and self.kind == "onrobot":
            self.filter_code = count
        elif cmd == CMD_SET_SPEED and self.kind == "onrobot":
            self.speed_code = count

    def _run(self) -> None:
        """Send on the box's own clock: record k at t0 + k / rate. A box's clock does not wait for
        the host that reads it; when this thread was held up (a busy host), the records due meanwhile
        go out at once, as they would have been queued in the reader's socket, so the rate and the
        sequence stay the box's. A hold-up of more than :data:`MAX_BACKLOG_S` loses what is older."""
        t0 = time.perf_counter()
        period = 1.0 / self.rate_hz
        k = 0  # records due so far
        while not self._stop.is_set():
            now = time.perf_counter()
            self._sock.settimeout(max(1e-4, min(5e-4, t0 + k * period - now)))
            try:
                data, addr = self._sock.recvfrom(64)
                self._command(data, addr, now - t0)
            except (TimeoutError, BlockingIOError):
                pass
            except OSError:
                return
            now = time.perf_counter()
            due = int((now - t0) / period) + 1
            if due - k > MAX_BACKLOG_S * self.rate_hz:
                k = due - int(MAX_BACKLOG_S * self.rate_hz)
            while k < due:
                if self.blocks is not None:  # the simulated cell, sampled at the record's time
                    self._send(self.load(k * period, self.blocks.sample(t0 + k * period)))
                else:
                    self._send(self.load(k * period))
                k += 1

    def _send(self, w: np.ndarray) -> None:
        self._ft += 1  # the gauges sample whether anyone listens
        f = self.faults
        if self.client is None or f.silent:
            return
        if f.gap:
            self._rdt += f.gap
            f.gap = 0
        self._rdt += 1
        if f.frozen and self._counts is not None:
            ints = self._counts
        else:
            counts = np.r_[w[:3] * self.cpf, w[3:] * self.cpt] * f.scale
            ints = tuple(int(max(-2**31, min(2**31 - 1, round(c)))) for c in counts)
        self._counts = ints
        rec = Record(self._rdt & 0xFFFFFFFF, self._ft & 0xFFFFFFFF, f.status, ints)  # type: ignore[arg-type]
        data = rec.pack()
        if f.wrong_size:
            data = data[:-1]
        if f.empty > 0:
            f.empty -= 1
            data = b""
        try:
            self._sock.sendto(data, self.client)
        except OSError:
            return
        self.sent += 1
        if self._remaining is not None:
            self._remaining -= 1
            if self._remaining <= 0:
                self.client = None


class SimBlockSource:
    """The simulated cell's wrench at the sensor, sampled on the box's clock.

    The cell computes a cycle of physics steps at once (run it with :class:`pegtube.sim.Paced`,
    which then waits out the period, or behind a controller's peer on its own clock). The box
    samples on its own clock, as a real one does: at wall time ``t`` it reports the step of the
    newest cycle that is due by then (one step per physics step after the cycle was computed), so
    the stream keeps the box's rate whatever the cell's timing, and the loop, reading at the end
    of a cycle, reads that cycle's last steps. Once the cycle's steps are used up (the next cycle
    is late) the last step is held for a cycle, and after that the load the arm settles to on its
    set-point: the cycle's mean. Not the last step for ever: a set-point step makes the arm's servo
    ring at the cycle rate (+-1.7 N while turning at 20 deg/s), and its last step, repeated while a
    busy host held the loop up, read as a steady 1.5 N contact in free air.

    (Once, every step was sent exactly once, played back over the cycle as the box's thread found
    it: its last steps were due just as the loop read, a thread held up by a millisecond made the
    loop read the cycle before, and the same seeded episode ended inserted, jammed or at 60 N.)
    """

    def __init__(self, cell: Any) -> None:
        self.cell = cell
        self._cycle = -1
        self._block = np.zeros((1, 6))
        self._mean = np.zeros(6)
        self._t0 = -math.inf

    def sample(self, t: float) -> np.ndarray:
        """The cell's wrench at the sensor at ``t`` (perf_counter seconds, not before the last call's)."""
        k, block = self.cell.sensor_block()
        if k != self._cycle and len(block):
            self._cycle, self._block, self._t0 = k, np.asarray(block, float), time.perf_counter()
            self._mean = self._block.mean(axis=0)
        n = self._block.shape[0]
        i = max(0, int((t - self._t0) * n / self.cell.period_s))
        if i < n:
            return self._block[i]
        return self._block[-1] if i < 2 * n else self._mean


def sim_source(cell: Any) -> SimBlockSource:
    """The source for a simulated cell (see :class:`SimBlockSource`)."""
    return SimBlockSource(cell)


__all__ = ["EmulatorFaults", "RdtSensorEmulator", "SimBlockSource", "sim_source"]
