"""The composed deployment: the robot side, sensor_io, safety and the controller in one process.

* :mod:`.host` — :class:`~.host.ComposedHost`, the components with their nodes and fault
  monitors on one session, and :class:`~.host.ComposedTick`, one tick through them;
* :mod:`.realtime` — the loop thread at SCHED_FIFO, memory locked, the collector out;
* :mod:`.timing` — the loop's own state → command latency and deadline misses;
* ``python -m comanip.services.composed`` — the process (``comanip up --composed``).

See docs/deployment.md.
"""
