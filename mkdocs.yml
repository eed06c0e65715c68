site_name: usv-mujoco
site_description: A MuJoCo simulator and RL suite for unmanned surface vessel path planning
repo_name: usv-mujoco
docs_dir: docs
site_dir: site
strict: true
# The scripts beside the pages build the reference and the generated tables; they are not pages
# (nor is the baselines' tables.md beside their figures: the results page holds its tables).
exclude_docs: |
  *.py
  paper/baselines/tables.md

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
    - search.highlight

nav:
  - Home: index.md
  - Get started: get-started.md
  - Concepts:
      - The vessel: concepts/vessel.md
      - Scenes, tasks and rewards: concepts/scenes.md
      - Profiles and levers: concepts/profiles.md
  - Guides:
      - dm_control: guides/dm-control.md
      - Gymnasium: guides/gymnasium.md
      - SB3 and CleanRL: guides/sb3-cleanrl.md
      - Batches: guides/batches.md
      - Sensitivity studies: guides/sensitivity.md
      - Replays: guides/replays.md
  - Reproducing the paper:
      - Running: paper/running.md
      - Interrupted runs and resuming: paper/resuming.md
      - What is verified on load: paper/verified.md
      - Results: paper/results.md
  # Generated at build time by docs/gen_reference.py, one page per module found on disk.
  - Reference: reference/
  - Development:
      - Layers: development/layers.md
      - Extending: development/extending.md
      - Tests and benchmarks: development/benchmarks.md

plugins:
  - search
  - gen-files:
      scripts:
        - docs/gen_reference.py
  - literate-nav:
      nav_file: SUMMARY.md
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # The docstrings are Markdown (tables, code spans), not Google or NumPy sections.
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            show_signature_annotations: true
            separate_signature: true
            filters: ["!^_"]
            heading_level: 1

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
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
    unrecognized_links: warn
