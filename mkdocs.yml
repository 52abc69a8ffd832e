# The docs site: pip install -e ".[docs]" && mkdocs serve (or mkdocs build --strict,
# as .ci/run does). The pages are docs/; RELIABILITY.md, BENCHMARKS.md and CHANGELOG.md
# stay at the top level and are included into their pages (pymdownx.snippets).
site_name: hexbridge
site_description: SUMO co-simulation of self-organising air traffic on a hexagonal airspace
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The model: model.md
  - Running:
      - Runs: running.md
      - On a cluster: cluster.md
  - Studies:
      - Results and how to reproduce them: studies.md
      - Study files and reports: study-files.md
  - Claims and verdicts:
      - The publication's verdicts: verdicts.md
      - Writing and judging claims: claims.md
  - Regimes: regimes.md
  - Capacity: capacity.md
  - Audit: audit.md
  - Exports: exports.md
  - Policies: policies.md
  - Data dictionary: tables.md
  - API:
      - Guide: api.md
      - "Reference: the package": reference/api.md
      - "Reference: the model": reference/model.md
      - "Reference: a run": reference/sim.md
      - "Reference: exports and statistics": reference/export.md
  - Command line: reference/cli.md
  - Reliability: reliability.md
  - Benchmarks: benchmarks.md
  - Development: development.md
  - Changelog: changelog.md

exclude_docs: |
  /hooks/

hooks:
  - docs/hooks/cli_reference.py

watch:
  - hexbridge
  - RELIABILITY.md
  - BENCHMARKS.md
  - CHANGELOG.md

validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
      # the anchors GitHub gives headings (tests/test_docs.py checks the links by them)
      slugify: !!python/object/apply:pymdownx.slugs.slugify
        kwds:
          case: lower
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [!relative $config_dir]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            extensions:
              - docs/hooks/griffe_roles.py:SphinxRolesAsCode
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
