"""Coverage planning (Algorithm 1). Pure numpy/shapely: imports nothing else from the package.

* :mod:`~quadinspect.planning.coverage` — :func:`boustrophedon` (Algorithm 1), :func:`path_length`;
  the paper's ``M(x, y)`` is the numpy array ``M[y, x]`` of shape (H, W) = (cells along y, along x).
* :mod:`~quadinspect.planning.grid` — :func:`site_grid`: cells, centres and free/blocked map of a site.
* :mod:`~quadinspect.planning.geometry` — :func:`coverage_fraction`, :func:`cell_coverage`.
* :mod:`~quadinspect.planning.route` — site.json → grid → Algorithm 1 → the route.json record (the
  ``quadinspect plan`` command, which also draws route.png, is :mod:`quadinspect.plan_command`).
"""
