site_name: hte-sweep
site_description: Batch parameter sweeps of energy flow in ISO 10068:2012 human-tool biomechanical systems
docs_dir: docs
exclude_docs: |
  /_ext/
strict: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - search.highlight
    - content.code.copy

markdown_extensions:
  - tables
  - toc:
      permalink: true
  - admonition
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.snippets:
      base_path: [.]  # docs/changelog.md includes CHANGELOG.md of the repository's root
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # The docstrings are prose with doctest examples, not sections;
            # the extension turns the examples into code blocks.
            docstring_style: null
            extensions:
              - docs/_ext/doctest_blocks.py:DoctestBlocks
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_signature_annotations: true
            separate_signature: true

nav:
  - Overview: index.md
  - User guide:
      - Python API: python-api.md
      - Sweeps from a YAML config: sweeps.md
      - Waveforms: waveforms.md
      - Random and recorded forces: random.md
      - Periodic steady state: steady-state.md
      - Integrators and step size: integrators.md
      - Coefficient scales and sensitivity: sensitivity.md
      - "Analysis: D_K, reports and plots": analysis.md
      - Vibration measures: measures.md
      - Gloves (ISO 10819): gloves.md
      - Models: models.md
      - Fitting to measured impedance: fitting.md
      - Dataset schema: schema.md
      - Reliability: reliability.md
  - Reference:
      - Config reference: config.md
      - API reference: api.md
      - Physics and numerics: physics.md
  - Development:
      - How the code is organised: architecture.md
      - Benchmarks: benchmarks.md
      - Development: development.md
      - Changelog: changelog.md
