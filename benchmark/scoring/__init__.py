"""Scoring: the metric functions (pure functions of arrays), the signals of one run they
read, the metric records with :func:`~cueing_bench.scoring.metrics.score`, and the
statistics of the leaderboard (bootstrap, rank tests)."""
