"""A worker process for the arc fits of a partial rotation on a real robot (see ``arcstop``).

Started as ``python -m pegtube.control._arcworker`` with pipes on stdin and stdout: it reads
pickled ``(function, args, kwargs)`` jobs and writes back pickled ``("ok", result)`` or
``("error", text)``, one per job, in order. A plain subprocess, not ``multiprocessing``: a
spawned pool re-imports the user's main script in the child, which breaks any script without a
``__main__`` guard; this worker imports nothing of the caller's.
"""

from __future__ import annotations

import pickle
import sys


def main() -> int:
    inp, out = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # a stray print must not corrupt the result stream
    import scipy.optimize  # noqa: F401  (the fit's dependencies, loaded before the first job)

    import pegtube.control.arcstop  # noqa: F401

    pickle.dump(("ready", None), out)
    out.flush()
    while True:
        try:
            fn, args, kwargs = pickle.load(inp)
        except EOFError:
            return 0
        try:
            reply: tuple[str, object] = ("ok", fn(*args, **kwargs))
        except Exception as exc:  # reported to the parent, which stops using the worker
            reply = ("error", f"{type(exc).__name__}: {exc}")
        pickle.dump(reply, out)
        out.flush()


if __name__ == "__main__":
    sys.exit(main())
