# API reference of avsm_torch, generated from the docstrings (Google style) by mkdocstrings.
#   pip install ".[docs]" && python tools/build_docs.py      (mkdocs build --strict: warnings fail)
site_name: avsm_torch
site_description: Proto-object audio-visual saliency as fixed-weight PyTorch modules
docs_dir: docs
site_dir: site
strict: true
nav:
  - Home: index.md
  - Zoo: api/zoo.md
  - Models: api/models.md
  - Deployment: api/deploy.md
  - Building blocks: api/blocks.md
  - Visualisation: api/viz.md
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: google
            # The docstrings document related parameters together ("min_level, max_level: ..."),
            # which griffe reads as one name: no warning for that, every other warning counts.
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
