site_name: stereodepth
site_description: Depth from images, built the way the stereo literature describes it.
repo_url: ""
docs_dir: docs
hooks:
  - docs/hooks/explorer.py
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.snippets:
      check_paths: true
  - pymdownx.highlight
  - pymdownx.arithmatex:
      generic: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            docstring_style: auto
            docstring_options:
              default: google
              per_style_options:
                google: {warnings: false}
                numpy: {warnings: false}
                sphinx: {warnings: false}
            show_source: false
            show_root_heading: true
            show_submodules: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            heading_level: 2
not_in_nav: |
  /gallery/*
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Conventions: conventions.md
  - The command line: cli.md
  - Pipelines and TOML: pipeline.md
  - Gallery: gallery.md
  - Guides:
      - Geometry and rectification: geometry.md
      - "Multi-view: SfM, undistortion, COLMAP": mvs.md
      - Global optimizers: optimizers.md
      - The cost study: cost_study.md
      - Monocular depth and fusion: mono.md
      - "Depth completion: LiDAR and images": completion.md
      - "MVSNet: learned multi-view stereo": mvsnet.md
      - Depth from light and view morphing: active.md
      - Depth from focus and defocus: focus.md
      - "Scale-out: batches, tiles, video": scale-out.md
      - "Looking at results: the viewer": viewer.md
      - "Logging to Rerun": rerun.md
      - The depth–disparity explorer: explorer.md
      - Open3D interop and TSDF fusion: tsdf.md
  - API reference:
      - stereodepth: api/stereodepth.md
      - Matching costs: api/cost.md
      - Aggregation: api/aggregate.md
      - Optimization: api/optimize.md
      - Refinement: api/refine.md
      - Depth and 3D: api/depth.md
      - Geometry: api/geometry.md
      - File formats: api/io.md
      - Datasets: api/datasets.md
      - Metrics and benchmark: api/metrics.md
      - Monocular depth: api/mono.md
      - Depth completion: api/completion.md
      - Multi-view stereo: api/mvs.md
      - Batches, tiles, video: api/batch.md
      - Learned stereo: api/learned.md
      - Depth from light: api/active.md
      - Depth from focus: api/focus.md
      - Interop and TSDF fusion: api/interop.md
