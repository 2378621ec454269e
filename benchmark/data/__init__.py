"""The data layer: the :class:`~cueing_bench.data.dataset.Dataset` type, the built-in
catalogue (``datasets/manifest.toml``, file loading and validation) and the synthetic
signal generators."""
