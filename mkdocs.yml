site_name: crane
site_description: >-
  Gait optimisation of the CRANE planar biped: a hybrid-dynamics simulator on Pinocchio, constrained
  inverse kinematics and constrained DDPG on TorchRL.
docs_dir: docs
strict: true

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

extra_css:
  - assets/extra.css

hooks:
  - docs/hooks.py

exclude_docs: |
  hooks.py
  results/

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocs-jupyter:
      include: ["notebooks/*.py"]
      execute: false
      cache: false
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false
              warn_unknown_params: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The simulator: simulator.md
  - The walker: walker.md
  - The MuJoCo engine: mujoco.md
  - Configuration: configuration.md
  - Inverse kinematics: ik.md
  - CDDPG and the correctors: learning.md
  - The reproduction: reproduction.md
  - Results: results.md
  - Extending crane: extending.md
  - Notebooks:
      - "01 The model and its dynamics": notebooks/01_model_and_dynamics.py
      - "02 IK: singularity and limits": notebooks/02_ik_singularity_constraints.py
      - "03 CDDPG training": notebooks/03_cddpg_training.py
      - "04 Stairs": notebooks/04_stairs.py
      - "05 Stepping stones": notebooks/05_stepping_stones.py
      - "06 The closed-loop residual": notebooks/06_closed_loop_residual.py
  - API reference:
      - crane_dynamics: api/crane_dynamics.md
      - crane_ik: api/crane_ik.md
      - crane_rl: api/crane_rl.md
