"""The built-in data of cueing-bench (``cueing_bench.datasets``): the catalogue
``manifest.toml``, the trajectories in ``trajectories/`` and the JSBSim scripts in
``jsbsim/``. Data only: read it through :mod:`cueing_bench.data.catalog`."""
