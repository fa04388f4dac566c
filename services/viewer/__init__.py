"""viewer: a live (or recorded) run shown with rerun (``comanip view``, the ``view`` extra).

* :mod:`.scene` — :class:`Scene`, which turns comanip messages into rerun entities: the arm's
  joint transforms and links from the services' own kinematic model, the force and normal
  arrows (estimated, and in the sim the true ones), time series of the forces, W, the signed
  distance and the tool angle; decimated to ``max_rate_hz`` a key.

rerun-sdk is imported only by the code that uses it (``pip install -e '.[view]'``).
"""
