# The documentation site: `mkdocs build --strict` (pip install ".[docs]"), output in site/.
site_name: casshell
site_description: Equilibrium shapes of thin axisymmetric morphoelastic shells
docs_dir: docs
strict: true
# every link, anchor and page checked (with --strict a problem stops the build)
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

# docs/model.md is the source of the model pages (split by docs/hooks/generated.py);
# the hooks are code, not pages
exclude_docs: |
  hooks/
  model.md

hooks:
  - docs/hooks/generated.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - navigation.top
    - content.code.copy
    - search.highlight

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences

extra_javascript:
  - javascripts/mathjax.js
  - https://cdn.jsdelivr.net/npm/mathjax@3/es5/tex-mml-chtml.js

plugins:
  - search
  - mkdocs-jupyter:
      include: ["notebooks/*.py"]
      execute: !ENV [CASSHELL_DOCS_EXECUTE, true]   # false: a quick build without the notebooks run
      allow_errors: false
      include_source: true
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            extensions:
              - docs/hooks/private_parameters.py:PrivateParameters
            docstring_style: numpy
            show_root_heading: true
            show_root_full_path: false
            show_source: false
            show_signature_annotations: true
            separate_signature: true
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2

nav:
  - Getting started: index.md
  - User guide:
      - guide/index.md
      - Solve: guide/solve.md
      - Trace and branches: guide/branches.md
      - Equilibria and barriers: guide/equilibria.md
      - Fold curves and the phase diagram: guide/folds.md
      - Contact: guide/contact.md
      - Stability in m: guide/stability.md
      - The 3D check: guide/solid3d.md
      - Sweeps: guide/sweeps.md
      - Sweep files: sweeps.md
      - Fitting: guide/fitting.md
  - Tutorials:
      - A first solve: notebooks/first_solve.py
      - Branches: notebooks/branches.py
      - An energy landscape: notebooks/landscape.py
      - Shells against the 3D body: notebooks/shells_vs_3d.py
  - Model and conventions:
      - model/index.md
      - model/1-geometry.md
      - model/2-strains.md
      - model/3-energies.md
      - model/4-scenes-and-conventions.md
      - model/5-discretisation.md
      - model/6-results-and-error.md
      - model/7-stability-and-branches.md
      - model/7b-contact.md
      - model/7c-all-the-equilibria.md
      - model/7d-bifurcations-and-branch.md
      - model/7e-stability-against-non.md
      - model/7f-how-good-are.md
      - model/7g-fitting-the-theories.md
      - model/8-limitations.md
      - model/9-where-in-the.md
  - API reference:
      - reference/index.md
      - Solving: reference/solving.md
      - Continuation: reference/continuation.md
      - Analyses: reference/analyses.md
      - Fitting: reference/fitting.md
      - Results: reference/results.md
      - Scenes and models: reference/scenes.md
      - Figures and movies: reference/figures.md
      - Errors: reference/errors.md
  - Command line: cli.md
  - Changelog: changelog.md
  - About these docs: about.md
