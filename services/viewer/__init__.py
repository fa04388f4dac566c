"""viewer: a live (or recorded) run shown with rerun (``comanip view``, the ``view`` extra).

* :mod:`.scene` — :class:`Scene`, which turns comanip messages into rerun entities: the arm's
  joint transforms and links from the services' own kinematic model, the force and normal
  arrows (estimated, and in the sim the true ones), time series of the forces, W, the signed
  distance and the tool angle; the region, cone and surface; decimated to ``max_rate_hz`` a key;
* :mod:`.geometry` — the region's outline, the cone and the surface's mesh, as points;
* :mod:`.setup` — the region, θ_r, f_d and the surface, from the stack's settings;
* :mod:`.timing` — the loop's state → command latency and state spacing, by receive time.

rerun-sdk is imported only by the code that uses it (``pip install -e '.[view]'``).
"""
