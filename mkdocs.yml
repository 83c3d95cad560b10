site_name: robust_centroidal
site_description: Robust centroidal motion generation for legged robots (stochastic SCP, whole-body DDP, Monte Carlo trials)
repo_name: robust_centroidal
docs_dir: docs
strict: true
# the report tables kept beside the figures are data, not pages
not_in_nav: |
  figures/*.md
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: teal
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: google
            docstring_options:
              returns_multiple_items: false
              returns_named_value: false
            show_root_heading: true
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            merge_init_into_class: true
            heading_level: 2
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
hooks:
  - scripts/mkdocs_hooks.py
validation:
  links:
    absolute_links: warn
    unrecognized_links: warn
    anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Guides:
      - Configs: guide/configs.md
      - Campaigns: guide/campaigns.md
      - Files: guide/files.md
      - 3-D viewer and HTML report: guide/viewer.md
      - Architecture: guide/architecture.md
  - Reference:
      - Python API: api.md
      - Command line: cli.md
  # Every page under studies/ and decisions/ joins its section (scripts/mkdocs_hooks.py): a
  # new page needs no entry here; these fix the order of the first ones.
  - Studies:
      - studies/index.md
      - studies/paper.md
      - studies/closed_loop.md
      - studies/mpc.md
      - studies/sweeps.md
      - studies/calibration.md
      - studies/robots.md
      - studies/performance.md
      - studies/risk_allocation.md
      - studies/engines.md
  - Decisions:
      - decisions/index.md
  - Writing the docs: contributing.md
  - Changelog: changelog.md
