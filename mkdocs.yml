site_name: amrls
site_description: The Aggregated Multiple Reinforcement Learning System (AMRLS), compiled with numba
docs_dir: docs
site_dir: site
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
exclude_docs: |
  _griffe/
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            extensions:
              - docs/_griffe/sphinx_roles.py:SphinxRoles
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            heading_level: 2
validation:
  links:
    not_found: warn
    anchors: warn
nav:
  - Home: index.md
  - Measured beside published:
      - Overview: results/index.md
      - Maze (§5.1): results/maze.md
      - Pursuit (§5.2): results/pursuit.md
      - Cart-pole (§5.3): results/cartpole.md
      - Mountain car (§5.4): results/mountain-car.md
      - Aircraft pitch (§5.5.1): results/pitch.md
      - GARL on the cart-pole (§4.2.1): results/garl.md
      - 747 altitude (§5.5.2, §4.2.2): results/altitude.md
      - HGATDRL on the 747 (§4.4.2, §5.5.2): results/hybrid.md
      - "The league, dissertation settings (seed 1)": league-runs/dissertation-league-seed1.md
      - "The open league (seed 0)": league-runs/open-league-seed0.md
      - "The league, dissertation settings (seed 0)": league-runs/dissertation-league-seed0.md
  - Your own environment: own-environment.md
  - Coming from Stable-Baselines3: sb3.md
  - GA policy search (GARL): evolution.md
  - Aircraft pitch control: pitch.md
  - Boeing 747 altitude control: altitude.md
  - Experience cloning and HGATDRL: hybrid.md
  - Output files: outputs.md
  - Running on a cluster (Ray): cluster.md
  - Beyond the dissertation: ensemble-quality.md
  - Aggregation rules and weights: rules.md
  - Choosing the default ensemble: ensemble-default.md
  - Bad input and limits: robustness.md
  - Feature maps: features.md
  - The maze: maze.md
  - Performance: performance.md
  - Contributing: contributing.md
  - API reference:
      - Overview: api/index.md
      - Agents and training: api/agents.md
      - Specifications: api/specs.md
      - Feature maps: api/features.md
      - Task protocol: api/tasks.md
      - GARL and HGATDRL: api/evolution.md
