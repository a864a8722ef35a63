site_name: wwtp-bench
site_description: A control-theoretic comparison workbench for the aeration of the IWA BSM1 activated-sludge plant
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            show_if_no_docstring: false
nav:
  - Home: index.md
  - User guide: guide.md
  - The plant and its validation: validation.md
  - BSM2, unit by unit: bsm2.md
  - Studies:
      - The ITPI study (main job): studies/instruction_time.md
      - The ITPI ablation: studies/itpi_ablation.md
      - Controller comparison: studies/controller_comparison.md
      - BSM1 scoreboard: studies/bsm1_scoreboard.md
      - BSM2 scoreboard: studies/bsm2_scoreboard.md
      - The DO loop: studies/do_loop_analysis.md
      - Set-point sweep: studies/setpoint_sweep.md
      - Ammonia-based aeration control: studies/abac.md
      - Electricity tariffs: studies/tariffs.md
      - Deep RL beside ITPI: studies/deep_rl.md
  - Reliability: reliability.md
  - Speed: speed.md
  - API reference: api.md
