"""Everything written from a results table: the Markdown/HTML report, figures, tables,
the leaderboard, the regression gate (``compare``), the generated metric docs, the
citation and the escaping of text into each format. Reports read files, never live
objects."""
