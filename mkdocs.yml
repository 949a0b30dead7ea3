site_name: flightctl
site_description: >-
  Nonlinear and adaptive flight control on the F-16 benchmark: Lee & Kim (2001) backstepping and
  neural-network control, compiled with CasADi
docs_dir: docs
strict: true
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/flightctl_docs.py
validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/hooks/plain_docstrings.py:PlainDocstrings
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            members_order: source
            filters: ["!^_"]
            docstring_style: google
            show_signature_annotations: true
            separate_signature: true
            heading_level: 2

nav:
  - Getting started: index.md
  - Tutorials:
      - tutorials/index.md
      - Reproduce the paper from Python: tutorials/reproduce.md
      - Fly your own scenario: tutorials/scenario.md
      - Write a new controller: tutorials/controller.md
      - Run a campaign and read its summary: tutorials/campaign.md
      - Tune gains: tutorials/tuning.md
      - Run the league: tutorials/league.md
      - Train a residual policy (PPO): tutorials/rl.md
  - How-to guides:
      - Fly one run (simulate): howto/simulate.md
      - Scenario and modeling-error files: howto/scenario-files.md
      - Controllers, gains and the registry: howto/controllers.md
      - Monte Carlo campaigns: howto/campaigns.md
      - Campaigns on a Dask cluster: howto/dask.md
      - Notebooks: howto/notebooks.md
      - The compile cache: howto/compile-cache.md
      - Actuators and sensors: howto/actuators-sensors.md
      - Wind, turbulence, gusts and failures: howto/wind-turbulence-failures.md
      - 3-D replay (Tacview ACMI): howto/replay-3d.md
      - Interactive reports: howto/interactive-reports.md
      - The controller league: howto/league.md
      - Gain tuning: howto/tuning.md
      - Falsification (falsify): howto/falsify.md
      - Reinforcement-learning environments: howto/rl.md
  - Reference:
      - API:
          - reference/api/index.md
          - Simulation: reference/api/simulation.md
          - Controller interface: reference/api/interface.md
          - Built-in controllers: reference/api/controllers.md
          - Plant model: reference/api/plant.md
          - Analysis: reference/api/analysis.md
          - Modeling error: reference/api/uncertainty.md
          - Campaigns, league and tuning: reference/api/studies.md
      - Command line: reference/cli.md
      - File formats: reference/formats.md
      - The F-16 plant commands: reference/plant.md
      - Layout: reference/layout.md
      - Known limitations: reference/limitations.md
  - Theory:
      - The paper's method: theory/method.md
      - Theorem 2 and the R1 correction: theory/theorem2.md
      - Errata: theory/errata.md
      - Derivations and modelling choices: theory/derivations.md
      - What is implemented: theory/implementation.md
      - The added controllers: theory/added-controllers.md
      - Lyapunov monitoring: theory/lyapunov.md
      - The paper's assumptions: theory/assumptions.md
  - Validation:
      - Reference checks: validation/index.md
      - What the tests compare against: validation/tests.md
      - DAVE-ML and NASA's check cases: validation/checkcases.md
  - Results:
      - The fair comparison: results/fair-comparison.md
      - Tuned at equal effort: results/tuning.md
      - The Table-1 campaign: results/campaigns.md
      - The default league: results/league.md
      - The fault grid: results/fault-grid.md
      - Gains per flight condition: results/schedules.md
      - The default fair league: results/fair-league.md
      - Performance: results/performance.md
      - AeroBench's GCAS and its falsification: results/aerobench-gcas.md
