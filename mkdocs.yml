# The documentation site: `make docs` builds it into site/ with --strict (a broken link or
# anchor, a page missing from the nav, a bad cross-reference fails the build). The index,
# the API and CLI references, the gallery and the error pages' nav are generated at build
# time by docs/site_hooks.py.
site_name: stlc
site_description: Signal Temporal Logic specs compiled to robustness kernels, and a model-based MPC that optimises them
docs_dir: docs
site_dir: site
use_directory_urls: false
exclude_docs: |
  *.py
  __pycache__/

theme:
  name: material
  features:
    - navigation.sections
    - search.suggest
    - content.code.copy

hooks:
  - docs/site_hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_root_heading: true
            show_root_full_path: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true
            heading_level: 3

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
      # GitHub's anchors (`#dense-time-stlc-eval---interpolation`), so a link works in both
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.highlight
  - pymdownx.superfences

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Guides:
      - Installing: install.md
      - The language: language.md
      - Signal schemas: schemas.md
      - Semantics: semantics.md
      - Trace files: traces.md
      - Streaming monitor: monitor.md
      - Editing and debugging specs: editing.md
      - The CLI's conventions: cli.md
      - "mbrl: model-based RL": mbrl.md
      - Your own task: own-task.md
      - Tasks: tasks.md
      - The planner: planner.md
      - Results: results.md
      - Falsification: falsification.md
      - Requirement mining: mining.md
      - Kernel benchmark: benchmarks.md
      - Architecture: architecture.md
  - Reference:
      - stlc API: reference/stlc.md
      - mbrl API: reference/mbrl.md
      - Command line: reference/cli.md
  - Error index: []
  - Gallery: gallery.md
