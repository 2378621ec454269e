# Documentation site: pip install -e '.[docs]' && mkdocs build --strict
# (offline: no plugin fetches anything at build time; the theme's web fonts are off)
site_name: cueing-bench
site_description: Open benchmark suite for G-seat force cueing algorithms
repo_url: https://github.com/cueing-bench/cueing-bench
edit_uri: ""
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - content.code.copy

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # the installed package (cueing_bench; the strict editable tree in tox)
          paths: []
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            separate_signature: true
            show_signature_annotations: true
            merge_init_into_class: true
            # an algorithm documents its keyword parameters (``**params``) by name
            docstring_options:
              warn_unknown_params: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

not_in_nav: |
  *.png

nav:
  - Home: index.md
  - Quick start: quickstart.md
  - Datasets and sign convention: datasets.md
  - Writing a plugin: plugins.md
  - Metrics: metrics.md
  - Leaderboard and statistics: leaderboard.md
  - The CI gate: ci.md
  - Architecture: architecture.md
  - Citing: citing.md
  - API reference:
      - Public API: api/index.md
      - "model: plant, seat, perception, problem": api/model.md
      - "data: datasets and generators": api/data.md
      - "sim: interface and closed loop": api/sim.md
      - "algorithms: the built-ins": api/algorithms.md
      - "scoring: metrics and statistics": api/scoring.md
      - "results and report": api/results.md
      - "runs: runs, executors, sweep, tune": api/runs.md
