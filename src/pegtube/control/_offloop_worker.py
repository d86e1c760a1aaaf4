"""The off-loop worker process (see :mod:`pegtube.control.offloop`).

Started as ``python -m pegtube.control._offloop_worker`` with pipes on stdin and stdout: it loads
every kernel an episode can use, writes ``("ready", n)`` (n: how many kernel signatures it had to
compile rather than load from numba's cache), then reads pickled
``(function, args, kwargs)`` jobs and writes back pickled ``("ok", result)`` or
``("error", exception)``, one per job, in order.
"""

from __future__ import annotations

import pickle
import sys


def main() -> int:
    """Its scheduling is set by the process that started it
    (:func:`pegtube.control.realtime.helps_the_loop`)."""
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # a stray print must not corrupt the result stream
    from pegtube.control.warmup import compiled_here, warm_kernels

    warm_kernels()
    pickle.dump(("ready", compiled_here()), out)
    out.flush()
    while True:
        try:
            fn, args, kwargs = pickle.load(inp)
        except EOFError:
            return 0
        try:
            reply: tuple[str, object] = ("ok", fn(*args, **kwargs))
        except Exception as exc:  # reported to the parent, raised there as if the call were local
            reply = ("error", exc)
        try:
            data = pickle.dumps(reply)
        except Exception as exc:
            data = pickle.dumps(("error", f"{type(reply[1]).__name__} could not be sent back: {exc}"))
        out.write(data)
        out.flush()


if __name__ == "__main__":
    sys.exit(main())
