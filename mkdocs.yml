# The documentation site: `mkdocs build --strict` (in .ci/run) writes it to site/ (ignored).
# The home page is README.md itself, and links out of docs/ (figures under results/, files
# under src/ and examples/) are served from the repository: tools/mkdocs_hooks.py.
site_name: utsd
site_description: Unsupervised Training Sequence Design
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

hooks:
  - tools/mkdocs_hooks.py

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            # utsd documents constants and attributes with `#:` comments above them
            extensions:
              - tools/griffe_comments.py:CommentDocstrings
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            show_if_no_docstring: false
            filters: ["!^_"]
            heading_level: 3

markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

nav:
  - Home: index.md
  - Usage guide: usage.md
  - Tutorial: tutorial.md
  - Architecture: architecture.md
  - Results: results.md
  - Running on a cluster: cluster.md
  - Integrations: integrations.md
  - Student simulator: simulator.md
  - API reference: api.md
  - Lab notebook: notebook.md

validation:
  nav:
    omitted_files: info
  links:
    not_found: warn
    absolute_links: warn
    unrecognized_links: warn
