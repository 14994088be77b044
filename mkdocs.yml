site_name: ptl-mj
site_description: Phased target learning (Zhou et al. 2019) for Thelen-muscle arms in MuJoCo
docs_dir: docs
site_dir: site

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - toc.follow
    - content.code.copy
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

# MkDocs 1.6's checks; `mkdocs build --strict` (make docs, tests/test_docs.py) turns each warning
# into an error: a page missing from the nav, a link to a missing page or anchor.
hooks:
  - scripts/mkdocs_hooks.py  # figures linked from outside docs/

validation:
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - attr_list
  - md_in_html
  - pymdownx.superfences
  - pymdownx.details

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_missing_types: false  # types are in the signatures or the text
              warn_unknown_params: false  # docstrings group parameters ("p, m, k, e0: ...")
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            merge_init_into_class: true

nav:
  - Home: index.md
  - The method: method.md
  - The environment: environment.md
  - Training and run directories: runs.md
  - Training configs: training.md
  - Experiments at scale: experiments.md
  - Gymnasium and Stable-Baselines3:
      - Gymnasium and baselines: gym.md
      - Batched environments: batched-envs.md
  - Computed muscle control and videos: cmc.md
  - Models:
      - The model and its validation: model.md
      - Arm26: arm26.md
      - Arm26 reaches: arm26_tasks.md
      - Bring your own arm: own_arm.md
      - OpenSim models in: osim.md
      - Evaluation across joints: evaluation_multijoint.md
  - Results:
      - Results: results.md
      - Does PTL help?: study.md
      - Performance: performance.md
      - Reproducibility: reproducibility.md
  - Development: development.md
  - API reference:
      - ptl_mj.physics: api/physics.md
      - ptl_mj.osim: api/osim.md
      - ptl_mj.suite: api/suite.md
      - ptl_mj.learn: api/learn.md
      - ptl_mj.control: api/control.md
      - ptl_mj.viz: api/viz.md
      - ptl_mj.gym: api/gym.md
      - ptl_mj.baselines: api/baselines.md
      - ptl_mj.study: api/study.md
      - Run directories, files, provenance, resources, commands: api/core.md
