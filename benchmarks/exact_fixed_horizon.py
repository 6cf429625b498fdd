"""The surface models on the fixed-horizon problem of ``benchmarks/fixed_horizon.py``.

That problem (plane waves, exact nonlocal solution, body ``[0, 2δ]³`` inside a 2δ collar
that carries the exact solution, jittered mesh) has **no free face**: the collar's outer
boundary is held.  Assembled with a surface model, the outer boundary is treated as a free
face, and since the whole body lies within ``2δ + h`` of it, every free row is a row of the
surface model's band.  So this measures how far each surface model changes the nonlocal
answer *inside its band*: the symmetric model changes only the cut balls (outer points
within δ of the outer boundary), whose rows are all held, so it gives plain LPS's answer;
the exact model's moment correction reaches every row of its band (``Σ_T H_T`` is fitted
over the band's patches), so it changes the answer there.

    python benchmarks/exact_fixed_horizon.py            # δ/h = 2, 3, 4; writes the JSON
"""
from __future__ import annotations

import json
import pathlib
import sys
import time

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import nlfem  # noqa: E402

import fixed_horizon as fh  # noqa: E402

JSON = pathlib.Path(__file__).with_suffix(".json")
MODELS = {"plain": None, "symmetric": "symmetric", "exact": "exact"}


def main(ratios=(2.0, 3.0, 4.0)):
    rows = []
    for ratio in ratios:
        prob = fh.Problem(ratio)
        model = nlfem.LPS(fh.DELTA, fh.LAM, fh.MU)
        for name, surf in MODELS.items():
            t = time.perf_counter()
            K = nlfem.assemble(prob.basis, model, surface=surf)
            uh, _ = prob.solve(K)
            err = prob.errors(uh)
            rows.append(dict(ratio=ratio, model=name, err=float(err["err"]),
                             nodal=float(err["nodal"]), seconds=time.perf_counter() - t))
            print(rows[-1], flush=True)
            del K
    JSON.write_text(json.dumps(dict(command="python benchmarks/exact_fixed_horizon.py",
                                    rows=rows), indent=1) + "\n")


if __name__ == "__main__":
    main(tuple(float(a) for a in sys.argv[1:]) or (2.0, 3.0, 4.0))
