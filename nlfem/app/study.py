"""Running scenes and convergence studies: the names of 0.1, re-exported.

The code lives in modules of one concept each; import from them in new code:

* :mod:`nlfem.app.problem` – the problem of a scene on a mesh: ``build_mesh``, materials,
  basis, constraint layers and their values, loads (body force, tractions, pressures),
  ``SceneProblem``, ``set_up``, ``assembly_arguments``;
* :mod:`nlfem.app.run` – ``run`` (the nonlocal and the local solve), ``RunResult``, the
  result files;
* :mod:`nlfem.app.accuracy` – L² norms and errors: ``l2_norm``, ``field_errors``,
  ``band_error``;
* :mod:`nlfem.app.convergence` – ``study`` over horizons and variants, rates, the table
  and the plot;
* :mod:`nlfem.app.progress` – ``Progress``, timed steps.

Every public name this module had is still importable from it
(``from nlfem.app.study import run, study, make_basis`` keeps working; ``Problem`` and
``band_elements``, renamed ``SceneProblem`` and ``error_band_elements``, with a
DeprecationWarning).
"""
from __future__ import annotations

from .._compat import renamed as _renamed
from .accuracy import BAND_WIDTH, band_error, error_band_elements, field_errors, l2_norm
from .convergence import (COLUMNS, StudyResult, check_variants, plot_study, rates,
                          scene_for_delta, study, study_columns, study_markdown, write_study)
from .problem import (SceneProblem, assembly_arguments, auto_pad, build_mesh, constrained_dofs,
                      coupling_region, dof_components, facet_area, interface_of, load_function,
                      make_basis, material_fields, prescribed_values, set_up, surface_loads)
from .progress import Progress
from .run import RunResult, output_paths, result_fields, run, write_outputs, write_run

__all__ = ["build_mesh", "material_fields", "make_basis", "constrained_dofs",
           "prescribed_values", "load_function", "l2_norm", "field_errors", "run", "RunResult",
           "study", "StudyResult", "write_study", "rates", "Progress", "scene_for_delta",
           "study_columns", "check_variants", "interface_of", "error_band_elements", "band_error",
           "SceneProblem", "set_up", "write_outputs", "auto_pad", "dof_components", "surface_loads",
           "facet_area", "assembly_arguments", "coupling_region", "output_paths",
           "result_fields", "write_run", "COLUMNS", "BAND_WIDTH", "study_markdown",
           "plot_study"]

#: release 0.2's spellings (one public name, one thing: CHANGELOG.md)
__getattr__ = _renamed(__name__, globals(), {"Problem": "SceneProblem",
                                             "band_elements": "error_band_elements"})
