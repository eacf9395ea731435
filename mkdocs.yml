# The API reference and the hand-written guides: `mkdocs build --strict` (README, "API reference").
# Offline by construction: no intersphinx-like inventories, no CDN assets (the theme's highlight.js is off;
# code is coloured by Pygments at build time), no analytics.
site_name: ailc
site_description: Adaptive iterative learning control experiments for robot manipulators
docs_dir: docs
site_dir: site
strict: true
validation:  # every link of a page checked, its #anchor included; --strict makes each finding an error
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn
use_directory_urls: false

theme:
  name: mkdocs
  highlightjs: false
  navigation_depth: 3

hooks:
  - scripts/mkdocs_offline_check.py  # fails the strict build on any asset the pages would fetch from the network

extra_css:
  - css/pygments.css
  - css/api.css

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.highlight:
      use_pygments: true
  - pymdownx.superfences

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - scripts/griffe_sphinx_roles.py  # Sphinx roles (:func:`x`) in the docstrings become links
              - griffe_pydantic:  # config blocks: each field with its type, default and Field(description=...)
                  schema: false
            docstring_style: numpy
            docstring_section_style: table
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            heading_level: 2
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: true
            show_if_no_docstring: false
            filters: ["!^_"]

nav:
  - Home: index.md
  - Using ailc:
      - Commands: commands.md
      - Configs: configs.md
      - The results file: results.md
      - Trusting the numbers: trust.md
      - Reports: report.md
      - Sweeps: sweep.md
      - Comparisons: comparisons.md
      - "Comparison: step check": compare-step-check.md
      - Convergence studies: convergence.md
      - MATLAB, CSV, editors, scripts: toolbox.md
      - Library use: library.md
  - Guides:
      - Robots (serial_dh, robot files): robots.md
      - URDF robots: urdf.md
      - Baselines: baselines.md
      - Scenarios: scenarios.md
      - Extending (new plant, new controller): extending.md
      - Architecture: architecture.md
      - Development (tests, lint, docs, CI): development.md
      - "Spec: the controller": spec/controller.md
      - "Spec: where the implementation departs": spec-departures.md
  - API reference:
      - Overview: api/index.md
      - ailc_cli (top level): api/ailc_cli.md
      - Config: api/config.md
      - Plants: api/plants.md
      - Controllers: api/controllers.md
      - Scenarios: api/scenarios.md
      - Engine: api/engine.md
      - Experiment and iteration loop: api/experiment.md
      - Storage: api/storage.md
      - Export: api/export.md
      - Report: api/report.md
      - Sweep: api/sweep.md
      - Convergence: api/convergence.md
      - Errors: api/errors.md
      - Base modules: api/base.md
