site_name: geomsim
site_description: Exact, fast geometric queries and particle collisions
docs_dir: docs
strict: true
nav:
  - Getting started: index.md
  - Contracts: contracts.md
  - Shapes:
      - shapes/index.md
      - Plane: shapes/plane.md
      - Sphere: shapes/sphere.md
      - Box: shapes/box.md
      - Cylinder: shapes/cylinder.md
      - Capsule: shapes/capsule.md
      - Heightfield: shapes/heightfield.md
      - TriangleMesh: shapes/mesh.md
      - Implicit: shapes/implicit.md
      - CSG: shapes/csg.md
      - LevelSet: shapes/levelset.md
  - Simulator: simulator.md
  - Scaling with Dask: dask.md
  - Testing other code: testing.md
  - API reference: api.md
  - Changelog: changelog.md
exclude_docs: |
  pictures.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
markdown_extensions:
  - pymdownx.snippets:
      check_paths: true
  - pymdownx.superfences
  - admonition
  - tables
