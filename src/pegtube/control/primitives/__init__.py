"""The motion primitives: one a file, each a generator that yields set-points and receives every
cycle's checked :class:`~pegtube.control.reading.Reading` (driven by
:meth:`pegtube.control.cycle.Cycle.run`), returning its result; they compose with ``yield from``.

Each takes the :class:`~pegtube.control.episode.Episode` (the parts, the configuration, the
state, the cycle) as its first argument. A phase is begun by the primitive that names it
(``PHASE`` in its module, or a ``phase`` argument); one called without a phase runs in its
caller's. Strategies and the sequencer run them through :class:`~pegtube.control.motions.Motions`.
"""

#: contact is declared after this many readings in a row above the touch force
TOUCH_CYCLES = 2
