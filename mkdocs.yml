site_name: scooplab
site_description: Run, log, replay and report dynamic-grasping experiments (PyBullet or the real rig).
docs_dir: docs
site_dir: build/site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - mkdocs-click
hooks:
  - docs/hooks/params_tables.py
  - docs/hooks/click_blocks.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            show_source: false
            docstring_style: google
            heading_level: 2
            show_root_heading: true
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Protocols: protocols.md
  - Paper A (scooping): paper-a.md
  - Paper B (tactile grasping): paper-b.md
  - Studies (tune, calibrate): studies.md
  - Writing an experiment: experiments.md
  - Checking a plugin: checking.md
  - Viewers and Foxglove: viewers.md
  - pytest on logged trials: pytest.md
  - The rig: rig.md
  - Importing a rig's logs: importing.md
  - Clusters (Ray): clusters.md
  - Crash safety: crash-safety.md
  - Performance: performance.md
  - Design: design.md
  - Reference:
      - CLI: reference/cli.md
      - Python API: reference/api.md
exclude_docs: |
  hooks/
