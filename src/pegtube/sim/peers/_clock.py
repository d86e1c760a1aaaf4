"""How late a simulated controller was on its own clock, and why.

A real controller sends on time: its clock has a real-time OS and a CPU of its own. A simulated
one computes the cell's physics between two sends, on the same computer as pegtube, and a
contact-heavy cycle can take longer than the period (the solver's iterations): its next send is
then late, and pegtube's command gap with it. The wall-clock tests tell the two apart with these
figures: a gap over two periods that the controller's own late send explains is not the loop's.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

#: a send later than this fraction of the period counts as late
LATE_FRACTION = 0.25
#: how many late sends are listed one by one (the count is always complete)
MAX_LATE_LISTED = 1000


@dataclass
class OwnClock:
    """The sends of one simulated controller against its schedule, and its physics steps [s]."""

    period_s: float
    send_late: int = 0
    worst_send_late_s: float = 0.0
    max_step_s: float = 0.0
    #: the late sends one by one: (due, late) [s], ``due`` on ``time.perf_counter``'s clock
    late_sends: list[tuple[float, float]] = field(default_factory=list)

    def sent(self, due: float, now: float, step_s: float = 0.0) -> None:
        """A send due at ``due`` went out at ``now`` (perf_counter), after ``step_s`` of this
        cycle's physics (a controller that computes before it sends: up to half a period of it
        is its normal cycle, not lateness)."""
        late = now - due - min(step_s, 0.5 * self.period_s)
        if late > LATE_FRACTION * self.period_s:
            self.send_late += 1
            self.worst_send_late_s = max(self.worst_send_late_s, late)
            if len(self.late_sends) < MAX_LATE_LISTED:
                self.late_sends.append((due, late))

    def cycle(self, backend: Any) -> float:
        """Step ``backend`` one cycle of physics, timed; the seconds it took."""
        t0 = time.perf_counter()
        backend.cycle()
        seconds = time.perf_counter() - t0
        self.max_step_s = max(self.max_step_s, seconds)
        return seconds

    def report(self) -> dict[str, Any]:
        return {"send_late": self.send_late, "worst_send_late_s": self.worst_send_late_s,
                "max_step_s": self.max_step_s, "late_sends": self.late_sends}
