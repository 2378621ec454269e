"""The run machinery: run configuration, planning, row tasks, executors (local processes
and Dask), the results store, the runner, sweeps and tuning.

(Named ``runs`` rather than ``run``: a subpackage ``cueing_bench.run`` would replace the
facade function :func:`cueing_bench.run` with itself the moment it is imported.)"""
