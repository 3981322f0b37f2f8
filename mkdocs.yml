# The docs site: docs/*.md plus the API reference from the docstrings (mkdocstrings).
# `make docs` builds it into site/ with --strict, so a broken link or anchor fails.
site_name: ddmr-env
site_description: Gymnasium environment for fault-tolerant trajectory tracking of a differential-drive robot, on a Rust core
docs_dir: docs
site_dir: site
theme:
  name: readthedocs
# docs_hooks.py: the home page is README.md (so the site's quickstart is the tested one),
# the Changes page is CHANGELOG.md,
# and the equations ($...$, $$...$$) become MathML at build time (no JavaScript, no CDN).
hooks:
  - docs_hooks.py
extra_css:
  - css/extra.css
nav:
  - Home: index.md
  - The environment: env.md
  - The model: model.md
  - Results: results.md
  - Leaderboard: leaderboard.md
  - Headroom: headroom.md
  - Reproducing the paper: paper.md
  - Reliability: reliability.md
  - Speed: speed.md
  - Code layout: layout.md
  - Changes: changelog.md
  - API reference: api.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            # docs_hooks.py: signature defaults CORE_DEFAULTS["key"] shown as the core's values
            extensions:
              - docs_hooks.py:CoreDefaults
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  links:
    not_found: warn
    anchors: warn
