# The documentation site: `make docs` (docs/gen_cli.py, mkdocs build --strict, docs/check_site.py).
site_name: rtrkit
site_description: Reconfigurable tendon-driven robots with lockable joints
docs_dir: docs
strict: true
use_directory_urls: false

theme:
  name: material
  font: false # no Google Fonts: the site builds and reads offline
  features:
    - navigation.sections
    - content.code.copy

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
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            show_if_no_docstring: false

markdown_extensions:
  - attr_list
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

nav:
  - Home: index.md
  - Command line: cli.md
  - Figure gallery: gallery.md
  - Model: model.md
  - Conventions: conventions.md
  - Plausible ranges: ranges.md
  - File formats:
      - formats/index.md
      - Robot file: formats/robot.md
      - Scenario file: formats/scenario.md
      - Measurement folder: formats/experiments.md
      - plan.json: formats/plan.md
      - program.json: formats/program.md
  - Statics: statics.md
  - Coupling: coupling.md
  - Calibration: calibration.md
  - Capture on the bench: capture.md
  - Workspace and dexterity: workspace.md
  - Confined spaces: confined.md
  - Planning: planning.md
  - Simulation: simulation.md
  - Actuation-pack protocol: protocol.md
  - Pack firmware: firmware.md
  - Browser viewer: viewer.md
  - Development: development.md
  - Performance:
      - Batch forward kinematics: performance-fk.md
      - Start-up: performance-startup.md
  - API:
      - Model: api/model.md
      - Analysis: api/analysis.md
      - Actuation pack: api/pack.md
      - Export: api/export.md
      - Planning: api/planning.md
      - Simulation: api/sim.md
      - Visualisation: api/viz.md
      - Command line: api/cli.md
