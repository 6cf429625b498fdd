site_name: nlfem
site_description: Nonlocal (peridynamic) weak forms on tetrahedral finite-element meshes, built on scikit-fem
docs_dir: docs
theme:
  name: mkdocs
  navigation_depth: 3
strict: true
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
  - admonition
  - attr_list
  - def_list
  - pymdownx.arithmatex:       # $...$ and $$...$$, typeset by the KaTeX copy in docs/javascripts
      generic: true
extra_javascript:
  - javascripts/katex/katex.min.js
  - javascripts/katex-init.js
extra_css:
  - javascripts/katex/katex.min.css
  - stylesheets/extra.css
exclude_docs: |
  gen_api.py
nav:
  - Home: index.md
  - Installation: install.md
  - Quick start: quickstart.md
  - Which model do I pick?: choosing.md
  - Scenes and the command line: scenes.md
  - Theory: theory.md
  - "Verification: what holds in the paper": verification.md
  - Material interfaces: interfaces.md
  - Free surfaces: surfaces.md
  - Speed, memory and scale: performance.md
  - Solving at scale: solvers.md
  - "Distributed runs (MPI + PETSc)": distributed.md
  - "Local–nonlocal coupling": coupling.md
  - "Reliability: hard cases": reliability.md
  - Patch-test convergence: patch_test.md
  - Writing your own model: extending.md
  - Tutorials:
      - Overview: tutorials/index.md
      - 1. Local elasticity with scikit-fem: tutorials/step1_local.md
      - 2. The LPS patch test: tutorials/step2_patch.md
      - "3. Horizon and quadrature: speed against error": tutorials/step3_horizon.md
      - 4. A bimaterial bar: tutorials/step4_bimaterial.md
      - 5. A sphere inclusion from Gmsh: tutorials/step5_sphere.md
      - 6. A corrected interface model: tutorials/step6_corrected.md
      - "7. Local–nonlocal coupling": tutorials/step7_coupling.md
      - 8. Free surfaces and a traction load: tutorials/step8_surface.md
  - API reference: api.md
