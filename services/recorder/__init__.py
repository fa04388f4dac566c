"""recorder: every key of a running stack to MCAP, and back onto Zenoh.

* :mod:`.catalogue` — which message class (and so which JSON schema) each key carries;
* :mod:`.mcap_writer` — :class:`McapRecorder`, a Zenoh subscriber that writes MCAP off the
  callback thread (``comanip record``, the experiments' ``run.mcap``);
* :mod:`.mcap_reader` — :func:`read_recording`, a recording read whole and checked (a truncated
  or corrupted file is refused with the offset and the reason);
* :mod:`.replay` — :func:`replay`, republishing a recording with its original timing.

File format and keys: ``docs/interfaces.md`` ("Recordings"); commands: ``docs/running.md``.
"""
