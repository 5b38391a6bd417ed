# The documentation site: guides in docs/, the API reference generated from the docstrings (mkdocstrings).
# Build: .ci/docs (mkdocs build --strict: every warning is an error). Tools: pip install -e '.[docs]'.
site_name: manip_planner
site_description: Collision-free motion planning for robot arms (APF-guided RRT-Connect on Pinocchio and MuJoCo)
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
  navigation_depth: 3
exclude_docs: |
  hooks.py
  griffe_rst.py
  render_recording.py
  layout_round4.tsv
hooks:
  - docs/hooks.py
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Concepts: concepts.md
  - Command line: cli.md          # generated from the argparse parsers (docs/hooks.py)
  - File formats:
      - Robot descriptions: formats/robot.md
      - Scenes: formats/scene.md
      - Regression suites: suites.md
      - Batch queries and results: formats/batch.md
  # "API reference" is appended by docs/hooks.py: one page per package, from the package tree
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/griffe_rst.py:SphinxRolesAsCode   # Sphinx roles in the docstrings shown as code
            docstring_style: google
            docstring_options:
              # the docstrings document related parameters together ("robot, scene: ..."), which griffe
              # reads as one unknown name; and types are mypy's to check (.ci/lint), not the docs build's
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_submodules: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
markdown_extensions:
  - toc:
      permalink: true
  - admonition
  - tables
  - fenced_code
