site_name: rexfs
site_description: Globally optimal grasps for a required external force set, with certificates anyone can check
docs_dir: docs
site_dir: site
strict: true
validation:
  links:
    anchors: warn        # a link to a heading that is not there fails the strict build
theme:
  name: material
  font: false            # no web fonts: the site works offline
  features:
    - navigation.sections
    - content.code.copy
  palette:
    primary: blue grey
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            show_source: false
            show_root_heading: true
            heading_level: 2
            members_order: source
            docstring_style: sphinx
hooks:
  - docs/hooks.py
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - Search: tutorials/search.md
      - Force closure: tutorials/closure.md
      - Reachability: tutorials/reach.md
      - Robot grasps: tutorials/grasp.md
      - Physics: tutorials/simulate.md
      - Forces for a controller: tutorials/forces.md
      - Sweeps and Dask: tutorials/sweeps.md
  - Reference:
      - Config files: config-format.md
      - Config reference: config.md
      - Results and certificates: results.md
      - API reference: api.md
  - Benchmarks: benchmarks.md
  - Architecture and extending: architecture.md
  - How to cite: cite.md
  - About these docs: about.md
