site_name: ARRL
site_description: Multi-modal legged locomotion with Automated Residual RL (Mini Cheetah with supporting sticks, MuJoCo)
docs_dir: docs
repo_url: null
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
  results/reduced-grid/**/*.csv
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - User guide:
      - Training: training.md
      - Learning design notes: learning.md
      - Modes and the mode machine: modes.md
      - Deployment: deployment.md
      - Experiments: experiments.md
      - Python API and examples: python-api.md
      - Examples: examples.md
      - Command limits: limits.md
      - Model notes: model.md
      - Robots, and how to add one: robots.md
      - Layout: layout.md
  - Results:
      - results/index.md
      - The quick preset: results/training.md
      - The paper's budget: results/paper-budget.md
      - Earlier presets and probes: results/training-history.md
      - Deployment: results/deployment.md
      - The bridge over UDP and in MIT's simulator: results/cheetah-software.md
      - The demo: results/demo.md
      - Gaits on four legs: results/gaits.md
      - A second robot, the Go1: results/robots.md
      - Timings and benchmarks: results/timings.md
      - The reduced grid: results/reduced-grid.md
      - What the full grid costs: results/sweep-cost.md
      - Reduced grid, report:
          - results/reduced-grid/report/table.md
          - results/reduced-grid/report/orderings.md
      - Reduced grid, sim2real:
          - results/reduced-grid/sim2real/table1_direct.md
          - results/reduced-grid/sim2real/table2_progressive.md
          - results/reduced-grid/sim2real/orderings.md
  - API reference:
      - arrl: api/arrl.md
      - arrl.model: api/model.md
      - arrl.sim: api/sim.md
      - arrl.robots: api/robots.md
      - arrl.controllers: api/controllers.md
      - arrl.modes: api/modes.md
      - arrl.envs: api/envs.md
      - arrl.learning: api/learning.md
      - arrl.deploy: api/deploy.md
      - arrl.experiments: api/experiments.md
  - Changelog: changelog.md
