site_name: granslip
site_description: Frictional slips of decompressed granular packings, by DEM
docs_dir: docs
strict: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Reference:
      - Config: reference/config.md
      - Table columns: reference/columns.md
      - Python API: reference/api.md
  - Methods: methods.md
  - Validation: validation.md
  - Performance: performance.md
  - Studies:
      - The paper's ensemble: studies/paper-ensemble.md
      - The quasistatic limit: studies/quasistatic-limit.md
      - The step schedule and the exponent: studies/schedules.md
      - The step schedule at N = 1000: studies/schedules-1000.md
      - Avalanches of the quasistatic path: studies/avalanches.md
      - Event-driven stepping: studies/event-stepping.md
  - How-to: howto.md
  - Extending: extending.md
  - Changelog: changelog.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
exclude_docs: |
  generate.py
  studies/data/
markdown_extensions:
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
