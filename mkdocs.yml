# The documentation site: docs/ as it is, plus docs/api.md's reference from the docstrings.
# Built with --strict by tests/docs/test_site.py (a broken link or a docstring that does not render fails).
site_name: heaparchive
docs_dir: docs
site_dir: site
strict: true
use_directory_urls: false
theme:
  name: readthedocs
nav:
  - Home: user-guide.md
  - Tutorial (notebook): tutorial.md
  - Python API: api.md
  - Definitions: definitions.md
  - Input formats: formats.md
  - Archive layout: archive-layout.md
  - Export: export.md
  - Operations: operations.md
  - Architecture: architecture.md
  - Dependencies: dependencies.md
  - Benchmarks: benchmarks.md
  - Stress and trust: stress.md
  - The paper's comparison: paper-comparison.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: sphinx
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: true
