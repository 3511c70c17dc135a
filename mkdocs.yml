# The docs site: `pip install -e ".[docs]"`, then `mkdocs build --strict` (into site/) or
# `mkdocs serve`. The pages are docs/*.md as they read on GitHub; docs_hooks/site.py makes
# README.md the index page and CHANGELOG.md a page, and rewrites links that point outside
# docs/ (see its docstring). tests/test_docs_site.py checks that every page is in the nav
# below or deliberately left out of it.
site_name: mjdrive
site_description: A MuJoCo benchmark for learning to drive a walled track from eight range sensors, with a torch DQN.
docs_dir: docs
# With repo_url set, links to files outside docs/ become links to them in the repository;
# without it (no public repository yet) they are shown as plain paths.
# repo_url: https://github.com/OWNER/mjdrive

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.suggest

hooks:
  - docs_hooks/site.py

markdown_extensions:
  - toc:
      permalink: true
      # GitHub's anchors (the pages link to them): lower case, non-ASCII letters kept.
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - tables
  - admonition
  - attr_list
  - footnotes
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          # `.`: the checkout, so `train` (installed as `mjdrive.train`) is found too.
          paths: [.]
          options:
            # `opt(default, help)` config fields: the help as the field's docstring.
            extensions: [docs_hooks/griffe_config_fields.py]
            docstring_style: google
            docstring_options:
              # Types come from the signatures (or are left out), not from the docstrings.
              warn_missing_types: false
            docstring_section_style: table
            # Each page's title names its module; a second module or an object on the
            # page sets show_root_heading.
            show_root_heading: false
            show_root_full_path: true
            show_source: false
            show_bases: true
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

# Strict mode fails on every warning: a missing page, a dangling link or anchor, a bad
# docstring.
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# Reports written by `mjdrive-reproduce` (docs/results/<study>/) are linked from the pages
# that discuss them, not listed in the nav.
not_in_nav: |
  /results/**/*.md

nav:
  - Home: index.md
  - Guide:
      - TASK.md
      - TRACKS.md
      - VECTOR.md
      - TRAINING.md
      - RENDERING.md
      - RELIABILITY.md
      - ARCHITECTURE.md
      - EXPORT.md
  - Results:
      - BENCHMARK.md
      - BASELINES.md
      - REPRODUCE.md
      - RESULTS.md
  - Notebook:
      - notebook/README.md
      - notebook/2026-12-14-80-minute-runs-and-decline-probes.md
      - notebook/2026-12-14-collision-bug-and-learner-probes.md
      - notebook/2026-12-14-render-speed.md
      - notebook/2026-12-14-rocking-ray-15-minute-study.md
      - notebook/2026-12-14-track-difficulty-and-oval-lap-time.md
      - notebook/2026-12-14-trainer-throughput.md
      - notebook/2026-12-14-where-the-runs-fail.md
      - notebook/2026-12-15-huber-studies-summary.md
      - notebook/2026-12-15-level-ray-long-runs-and-fine-tuning.md
      - notebook/2026-12-15-lr-decay-and-eps-floor.md
      - notebook/2026-12-15-technical-track-level-rays.md
      - notebook/2026-12-15-technical-track-rocking-rays.md
      - notebook/2026-12-15-tilted-rays-and-level-ray-study.md
      - notebook/2026-12-16-td-loss-mse-vs-huber.md
      - notebook/2026-12-17-a-core-for-the-learner.md
      - notebook/2026-12-17-a-replay-that-never-wraps.md
      - notebook/2026-12-17-choosing-the-final-policy-by-starts.md
      - notebook/2026-12-17-eq9-epsilon-after-a-traversal.md
      - notebook/2026-12-17-holding-a-traversal.md
      - notebook/2026-12-17-longer-runs-and-the-lap.md
      - notebook/2026-12-17-parity-and-throughput.md
      - notebook/2026-12-18-the-fixed-start-five-seeds.md
      - notebook/2026-12-25-the-papers-protocol-seed-0.md
  - API reference:
      - api/index.md
      - api/suite.md
      - api/gym_env.md
      - api/vector.md
      - api/centerline.md
      - api/evaluation.md
      - api/pretrained.md
      - api/benchmark.md
      - api/render.md
      - api/train.md
      - api/train-config.md
  - Changelog: changelog.md
