site_name: ghc_gym
site_description: Gymnasium environments of a KUKA arm driven by Generalized Hierarchical Control; the actions are the task priorities.
repo_name: ghc_gym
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
  palette:
    primary: deep orange
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Environments:
      - Overview: envs/index.md
      - KukaPrioritySwitch: envs/KukaPrioritySwitch.md
      - KukaLemniscate: envs/KukaLemniscate.md
      - KukaForce: envs/KukaForce.md
      - KukaObstacle: envs/KukaObstacle.md
      - KukaCrossing: envs/KukaCrossing.md
      - Direct actions and conditions: envs/direct-actions.md
  - The controller:
      - Priorities, controllers, engines: controller/index.md
      - The math: controller/math.md
      - Architecture and extending: controller/extending.md
  - Learning:
      - Training and evaluation: learning/index.md
      - Results: learning/results.md
      - Training on a cluster: learning/cluster.md
  - Reproducing the paper: reproducing.md
  - Performance: performance.md
  - Reliability: reliability.md
  - Robots and presets: robots.md
  - Development: development.md
  - API reference:
      - ghc_gym.controller: api/controller.md
      - ghc_gym.envs: api/envs.md
      - ghc_gym.schedules: api/schedules.md
      - ghc_gym.training: api/training.md
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true
extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
exclude_docs: |
  scripts/
