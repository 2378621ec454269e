"""The models (SPEC sections 2-4): the G-seat plant and the four-flap seat, perception
models, the exact response of an LTI system to piecewise-affine inputs, the real-time
filters, and the shared cueing problem with its LTI design model.

Lowest layer above the registry: it imports only ``cueing_bench.errors``,
``cueing_bench.units`` and ``cueing_bench.registry``.
"""
