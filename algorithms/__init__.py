"""Built-in cueing algorithms of cueing-bench.

Each module holds one algorithm; all register through the entry-point group
``cueing_bench.algorithms`` exactly like third-party plugins.
"""
