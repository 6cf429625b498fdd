"""Time and memory of the composite generator ``nlfem.app.meshes.inclusions`` (issue 19 §1).

Each case builds one mesh once, in a fresh process (so that the peak resident memory is
that of the case alone: Gmsh's and the MeshTet's), and records the wall time of
``inclusions(...)`` (Gmsh geometry, fragment, graded HXT mesh, conversion to a
``skfem.MeshTet`` with its facets and box-face boundaries), the tetrahedra, vertices,
P1 dofs (3 per vertex), the element quality and the peak memory (``ru_maxrss``).

    python benchmarks/inclusions_mesh.py [--cases small medium large] [--write | --docs]

``--write`` stores the results in ``benchmarks/inclusions_mesh.json`` and the table in
docs/scenes.md (between ``<!-- inclusions-mesh -->`` markers); ``--docs`` rewrites the
table from the stored JSON without meshing.
"""
from __future__ import annotations

import argparse
import json
import os
import platform
import re
import subprocess
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
JSON = os.path.join(ROOT, "benchmarks", "inclusions_mesh.json")
DOC = os.path.join(ROOT, "docs", "scenes.md")

#: 25 fibres along z through the unit cube (volume fraction 0.28), graded: h_interface
#: within fine_width of every fibre, h elsewhere; "large" is the ≈ 10⁶-dof composite
BASE = dict(shape="cylinder", axis="z", count=25, radius=0.06, gap=0.02, seed=0, h=0.05,
            fine_width=0.06)
CASES = {
    "small": dict(BASE, h_interface=0.03),
    "medium": dict(BASE, h_interface=0.018),
    "large": dict(BASE, h_interface=0.0125),
}


def one(kwargs: dict) -> dict:
    """Build the mesh of ``kwargs`` once in this process; its numbers."""
    import resource
    import time

    import gmsh
    import numpy as np

    from nlfem.app.meshes import inclusions, mesh_size, radius_ratio

    gmsh.initialize(interruptible=False)      # inclusions() uses this session: its log is ours
    gmsh.logger.start()
    load = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    mesh = inclusions(**kwargs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    phases = {}
    for line in gmsh.logger.get():
        m = re.search(r"Done meshing (\d)D \(Wall ([\d.e+-]+)s, CPU ([\d.e+-]+)s\)", line)
        if m:
            phases[f"gmsh_{m.group(1)}d"] = float(m.group(2))
    gmsh.logger.stop()
    gmsh.finalize()
    q = radius_ratio(mesh)
    return {"params": kwargs, "seconds": wall, "cpu_seconds": cpu, "load_before": load,
            **phases, "tetrahedra": int(mesh.t.shape[1]),
            "vertices": int(mesh.p.shape[1]), "dofs": int(3 * mesh.p.shape[1]),
            "inclusions": len(mesh.subdomains) - 1, "h_mean": mesh_size(mesh),
            "quality_min": float(q.min()), "quality_mean": float(np.mean(q)),
            "peak_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0}


def fresh(kwargs: dict) -> dict:
    """:func:`one` in a fresh Python process."""
    r = subprocess.run([sys.executable, __file__, "--one", json.dumps(kwargs)],
                       capture_output=True, text=True, cwd=ROOT)
    if r.returncode:
        raise RuntimeError(r.stderr.strip().splitlines()[-1] if r.stderr else "failed")
    return json.loads(r.stdout.strip().splitlines()[-1])


def table(rows: dict) -> str:
    head = ("| case | h_interface | tetrahedra | vertices | P1 dofs | wall time | CPU time | "
            "Gmsh 2D / 3D (wall) | peak memory | quality min / mean | load average |\n"
            "|---|---|---|---|---|---|---|---|---|---|---|")
    lines = [head]
    for name, r in rows.items():
        lines.append(f"| {name} | {r['params']['h_interface']:g} | {r['tetrahedra']:,} | "
                     f"{r['vertices']:,} | {r['dofs']:,} | {r['seconds']:.1f} s | "
                     f"{r['cpu_seconds']:.1f} s | {r.get('gmsh_2d', float('nan')):.1f} s / "
                     f"{r.get('gmsh_3d', float('nan')):.1f} s | "
                     f"{r['peak_mib']:.0f} MiB | {r['quality_min']:.2f} / "
                     f"{r['quality_mean']:.2f} | {r['load_before']:.1f} |")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    ap.add_argument("--write", action="store_true")
    ap.add_argument("--docs", action="store_true",
                    help="only rewrite the docs table from benchmarks/inclusions_mesh.json")
    ap.add_argument("--one", default=None, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.one is not None:
        print(json.dumps(one(json.loads(a.one))))
        return 0
    if a.docs:
        with open(JSON) as f:
            stored = json.load(f)
        rows, meta = stored["rows"], stored["meta"]
    else:
        rows = {}
        for name in a.cases:
            rows[name] = fresh(CASES[name])
            print(f"{name}: {json.dumps(rows[name])}", flush=True)
        meta = {"machine": f"{platform.processor() or platform.machine()}, "
                           f"{os.cpu_count()} cores", "base": dict(BASE)}
    text = table(rows)
    print(text)
    if a.write and not a.docs:
        with open(JSON, "w") as f:
            json.dump({"meta": meta, "rows": rows}, f, indent=1)
    if a.write or a.docs:
        note = (f"Produced by `python benchmarks/inclusions_mesh.py --write` ({meta['machine']}; "
                f"one fresh process per case, Gmsh threads = 1): 25 fibres along z through the "
                f"unit cube, radius {BASE['radius']:g}, gap {BASE['gap']:g}, h = {BASE['h']:g}, "
                f"fine_width = {BASE['fine_width']:g}, seed {BASE['seed']}; time of "
                "`inclusions(...)` "
                "(geometry, fragment, HXT mesh, MeshTet with facets and boundaries) as wall "
                "and CPU seconds of the process (Gmsh runs in it, on one thread), Gmsh's own "
                "2D and 3D meshing times from its log, the peak resident memory of the "
                "process, and the machine's 1-minute load average when the case started "
                "(the machine is shared: the wall time grows with the load, the CPU time "
                "does not).")
        doc = open(DOC).read()
        block = f"<!-- inclusions-mesh -->\n{note}\n\n{text}\n<!-- end inclusions-mesh -->"
        new, n = re.subn(r"<!-- inclusions-mesh -->\n(?:.*?\n)?<!-- end inclusions-mesh -->",
                         lambda _: block, doc, flags=re.S)
        if n != 1:
            raise SystemExit("docs/scenes.md has no <!-- inclusions-mesh --> block")
        open(DOC, "w").write(new)
        print(f"wrote {JSON} and {DOC}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
