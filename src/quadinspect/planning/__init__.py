"""Coverage planning (Algorithm 1). Pure numpy/shapely: imports nothing else from the package."""
