"""The composite generator ``nlfem.app.meshes.inclusions`` and its scene, ``nlfem info``.

Truths used: a mesh conforms to an interface when the boundary of every inclusion
(facets used once by its elements) is exactly the set of facets it shares with the
matrix and every other boundary facet lies on a box face.  Volumes: the vertices of
Γ lie on the sphere (cylinder), so the inclusion's elements fill a polyhedron inside
the convex hull of those vertices (V_h ≤ V) and, since for a point q = Σ λ_i v_i of a
triangle with vertices on a sphere of radius r ``|q − c|² = r² − ½ Σ λ_i λ_j |v_i −
v_j|² ≥ r² − e²/3`` (e the longest edge of Γ), it contains the ball (cylinder) of
radius ``sqrt(r² − e²/3)``: ``(1 − e²/(3r²))^{3/2} V ≤ V_h ≤ V`` (power 1 for a
cylinder).
"""
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest

from nlfem.app import meshes as M
from nlfem.app.scene import SceneError, load_scene, parse_scene
from nlfem.interface.geometry import FacetInterface

gmsh = pytest.importorskip("gmsh")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "composite_inclusions.toml"


def _sphere_distance(x, centers, r):
    return np.min([np.abs(np.linalg.norm(x - c[:, None], axis=0) - r) for c in centers], axis=0)


def _edges(mesh, facets):
    tri = mesh.p[:, mesh.facets[:, facets]]
    return np.concatenate([np.linalg.norm(tri[:, i] - tri[:, (i + 1) % 3], axis=0)
                           for i in range(3)])


def _subdomain_boundary(mesh, elems):
    """Facets used by exactly one element of ``elems``."""
    count = np.bincount(mesh.t2f[:, elems].ravel(), minlength=mesh.facets.shape[1])
    return np.flatnonzero(count == 1)


def _check_conforming(mesh, n):
    names = ["matrix"] + [f"inclusion{i + 1}" for i in range(n)]
    assert list(mesh.subdomains) == names
    allel = np.concatenate([mesh.subdomains[s] for s in names])
    assert np.array_equal(np.sort(allel), np.arange(mesh.t.shape[1]))     # a partition
    # every boundary facet lies on a box face (no crack, no doubled interface)
    bf = mesh.boundary_facets()
    faces = np.concatenate([mesh.boundaries[f] for f in M.BOX_FACES])
    assert np.array_equal(np.sort(faces), bf)
    pairs = M.subdomain_interfaces(mesh)
    assert set(pairs) == {("matrix", s) for s in names[1:]}
    sid = M.subdomain_ids(mesh, names)
    for k, s in enumerate(names[1:], start=1):
        own = _subdomain_boundary(mesh, mesh.subdomains[s])
        inner = own[mesh.f2t[1, own] >= 0]
        assert np.array_equal(inner, pairs[("matrix", s)])
        sides = np.sort(sid[mesh.f2t[:, inner]], axis=0)    # one element of each side
        assert np.all(sides[0] == 0) and np.all(sides[1] == k)
    assert math.isclose(M.element_volumes(mesh).sum(), float(np.prod(mesh.p.max(1) - mesh.p.min(1))),
                        rel_tol=1e-12)
    return pairs


@pytest.fixture(scope="module")
def spheres():
    kw = dict(h=0.3, h_interface=0.07, fine_width=0.14, shape="sphere", count=3, radius=0.17,
              seed=4, gap=0.06)
    return kw, M.inclusions(**kw)


def test_spheres_conform_and_have_the_volume_of_their_balls(spheres):
    kw, mesh = spheres
    pairs = _check_conforming(mesh, 3)
    centers = M.place_inclusions(3, 0.17, shape="sphere", gap=0.06, seed=4)
    r = kw["radius"]
    for k, c in enumerate(centers):
        f = pairs[("matrix", f"inclusion{k + 1}")]
        v = np.unique(mesh.facets[:, f])
        assert np.allclose(np.linalg.norm(mesh.p[:, v] - c[:, None], axis=0), r, atol=1e-9)
        e = _edges(mesh, f).max()
        assert e < 2 * kw["h_interface"]
        vol = M.element_volumes(mesh)[mesh.subdomains[f"inclusion{k + 1}"]].sum()
        exact = 4 / 3 * np.pi * r ** 3
        assert (1 - e ** 2 / (3 * r ** 2)) ** 1.5 * exact <= vol <= exact * (1 + 1e-12)
        fit = M.fit_interface(mesh, f)
        assert fit["shape"] == "sphere" and abs(fit["radius"] - r) < 1e-9
        assert np.allclose(fit["center"], c, atol=1e-9)


def test_cylinders_conform_and_have_the_volume_of_their_fibres():
    r, L = 0.12, 1.2
    centers = [[0.0, 0.3, 0.3], [0.0, 0.7, 0.62]]     # fibres along x: the x coordinate is ignored
    mesh = M.inclusions(h=0.3, h_interface=0.06, size=[L, 1.0, 1.0], shape="cylinder",
                        axis="x", centers=centers, radius=r)
    pairs = _check_conforming(mesh, 2)
    for k, c in enumerate(centers):
        f = pairs[("matrix", f"inclusion{k + 1}")]
        v = np.unique(mesh.facets[:, f])
        rho = np.linalg.norm(mesh.p[1:, v] - np.array(c[1:])[:, None], axis=0)
        assert np.allclose(rho, r, atol=1e-9)            # Γ: the lateral surface only
        # the fibre ends are on xmin and xmax
        ends = _subdomain_boundary(mesh, mesh.subdomains[f"inclusion{k + 1}"])
        ends = ends[mesh.f2t[1, ends] < 0]
        assert np.isin(ends, np.concatenate([mesh.boundaries["xmin"],
                                             mesh.boundaries["xmax"]])).all()
        e = _edges(mesh, f).max()
        vol = M.element_volumes(mesh)[mesh.subdomains[f"inclusion{k + 1}"]].sum()
        exact = np.pi * r ** 2 * L
        assert (1 - e ** 2 / (3 * r ** 2)) * exact <= vol <= exact * (1 + 1e-12)
        fit = M.fit_interface(mesh, f)
        assert fit["shape"] == "cylinder" and abs(fit["radius"] - r) < 1e-3 * r
        assert abs(abs(fit["axis"][0]) - 1) < 1e-6


def test_short_fibres_volume():
    r, L = 0.1, 0.5
    mesh = M.inclusions(h=0.3, h_interface=0.06, shape="cylinder", count=2, radius=r,
                        length=L, seed=2)
    _check_conforming(mesh, 2)
    c = M.place_inclusions(2, r, shape="cylinder", length=L, gap=r / 4, seed=2)  # default gap
    for k in range(2):
        elems = mesh.subdomains[f"inclusion{k + 1}"]
        f = _subdomain_boundary(mesh, elems)
        v = np.unique(mesh.facets[:, f])
        x = mesh.p[:, v] - c[k][:, None]
        assert np.all(np.abs(x[2]) <= L / 2 + 1e-9) and np.all(np.hypot(x[0], x[1]) <= r + 1e-9)
        lateral = np.isclose(np.hypot(x[0], x[1]), r, atol=1e-9)
        assert np.all(lateral | np.isclose(np.abs(x[2]), L / 2, atol=1e-9))
        e = _edges(mesh, f).max()
        vol = M.element_volumes(mesh)[elems].sum()
        exact = np.pi * r ** 2 * L
        assert (1 - e ** 2 / (3 * r ** 2)) * exact <= vol <= exact * (1 + 1e-12)


def test_grading():
    """Elements within fine_width of Γ have the size h_interface, those beyond the
    transition h (mean edge lengths; Gmsh's tetrahedra come out about 1.2–1.35× the
    target size, the edges on Γ itself about 1×)."""
    h, hi, w = 0.25, 0.05, 0.1
    c = np.array([[0.5, 0.5, 0.5]])
    mesh = M.inclusions(h=h, h_interface=hi, fine_width=w, size=[2.0, 1.0, 1.0], centers=c,
                        radius=0.2)
    d = _sphere_distance(mesh.p, c, 0.2)[mesh.t]
    x = mesh.p[:, mesh.t]
    edge = np.mean([np.linalg.norm(x[:, i] - x[:, j], axis=0)
                    for i in range(4) for j in range(i + 1, 4)], axis=0)
    near = d.max(axis=0) < w
    far = d.min(axis=0) > w + 2 * (h - hi)
    assert near.sum() > 1000 and far.sum() > 100
    assert 0.9 < edge[near].mean() / hi < 1.6
    assert 0.9 < edge[far].mean() / h < 1.6
    ge = _edges(mesh, M.subdomain_interfaces(mesh)[("matrix", "inclusion1")])
    assert 0.8 < ge.mean() / hi < 1.2


def test_deterministic_for_a_seed(spheres):
    kw, mesh = spheres
    again = M.inclusions(**kw)
    assert np.array_equal(mesh.p, again.p) and np.array_equal(mesh.t, again.t)
    a = M.place_inclusions(3, 0.17, gap=0.06, seed=4)
    b = M.place_inclusions(3, 0.17, gap=0.06, seed=5)
    assert not np.allclose(a, b)
    for c in (a, b):    # non-overlapping, gap kept, inside the box
        g = [np.linalg.norm(c[i] - c[j]) - 2 * 0.17 for i in range(3) for j in range(i)]
        assert min(g) >= 0.06
        assert np.all(c - 0.17 >= 0.06) and np.all(c + 0.17 <= 1 - 0.06)
    # the layout depends on the geometry and the seed only: a finer mesh keeps it
    centres = [[M.fit_interface(m, f)["center"] for f in M.subdomain_interfaces(m).values()]
               for m in (M.inclusions(h=0.3, h_interface=hi, count=2, radius=0.15, seed=3)
                         for hi in (0.1, 0.07))]
    assert np.allclose(centres[0], centres[1], atol=1e-9)


def test_volume_fraction():
    """From volume_fraction and count: r = (3 φ V_box / (4 π n))^(1/3) exactly, and the
    inclusions' volume within the bound of the module docstring."""
    vf, n = 0.1, 4
    r = (vf / n * 3 / (4 * np.pi)) ** (1 / 3)
    mesh = M.inclusions(h=0.3, h_interface=0.1, volume_fraction=vf, count=n, seed=0, gap=0.02)
    pairs = _check_conforming(mesh, n)
    vol = M.element_volumes(mesh)
    inc = np.concatenate([mesh.subdomains[f"inclusion{i + 1}"] for i in range(n)])
    e = max(_edges(mesh, f).max() for f in pairs.values())
    assert (1 - e ** 2 / (3 * r ** 2)) ** 1.5 * vf <= vol[inc].sum() <= vf * (1 + 1e-12)
    for f in pairs.values():
        assert abs(M.fit_interface(mesh, f)["radius"] - r) < 1e-9
    # from volume_fraction and radius: the count is round(φ V_box / V_ball)
    m2 = M.inclusions(h=0.3, h_interface=0.15, volume_fraction=0.02, radius=0.1, seed=0)
    assert len(m2.subdomains) - 1 == round(0.02 / (4 / 3 * np.pi * 0.1 ** 3)) == 5


def test_facet_interface_of_all_inclusions(spheres):
    """Γ = every sphere at once: the faceted signed distance is within the sagitta
    bound ``r − sqrt(r² − e²/3)`` of the exact distance to the spheres."""
    kw, mesh = spheres
    minus, plus = M.interface_sides(mesh)
    assert minus == ("matrix",) and plus == ("inclusion1", "inclusion2", "inclusion3")
    gam = FacetInterface(mesh, minus, plus)
    centers = M.place_inclusions(3, 0.17, gap=0.06, seed=4)
    r = 0.17
    e = _edges(mesh, gam.facets).max()
    x = np.random.default_rng(1).uniform(0, 1, size=(3, 2000))
    exact = np.min([np.linalg.norm(x - c[:, None], axis=0) - r for c in centers], axis=0)
    assert np.all(np.abs(-gam.signed_distance(x) - exact) <= r - np.sqrt(r ** 2 - e ** 2 / 3)
                  + 1e-12)   # the inclusions are the + side: d > 0 inside


def test_interface_sides_refuses_a_chain():
    mesh = M.box([8, 2, 2], size=[4.0, 1.0, 1.0])
    cx = mesh.p[0, mesh.t].mean(axis=0)
    mesh = mesh.with_subdomains({n: np.flatnonzero((cx > i) & (cx < i + 1))
                                 for i, n in enumerate("abcd")})
    with pytest.raises(ValueError, match="not a matrix with separate inclusions"):
        M.interface_sides(mesh)


BAD = [
    (dict(count=2, radius=0.6), "radius 0.6 too large for the box"),
    (dict(shape="cylinder", count=1, radius=0.1, length=1.5), "length 1.5 too large"),
    (dict(centers=[[0.3, 0.3, 0.3], [0.5, 0.4, 0.3]], radius=0.15), "inclusions 1 and 2 overlap"),
    (dict(centers=[[0.1, 0.5, 0.5]], radius=0.15), "inclusion 1 (center"),
    (dict(volume_fraction=0.8, radius=0.1), "unreachable: 191 spheres"),
    (dict(volume_fraction=0.3, radius=0.1, gap=0.1), "exceed the densest packing"),
    (dict(volume_fraction=0.3, radius=0.1, gap=0.03), "random placement could not place 72"),
    (dict(volume_fraction=1.2, radius=0.1), "volume_fraction must lie in (0, 1)"),
    (dict(count=3, radius=0.1, volume_fraction=0.1), "two of count, radius and volume_fraction"),
    (dict(count=3), "volume_fraction (or by centers and radius); got count"),
    (dict(count=3, radius=0.1, shape="cube"), "shape must be one of sphere, cylinder"),
    (dict(count=3, radius=0.1, length=0.3), "length applies to cylinders only"),
    (dict(count=3, radius=0.1, h=0.1, h_interface=0.2), "must not exceed h"),
    (dict(count=3, radius=0.1, h=0.005, h_interface=0.005), "the mesh would have about"),
    (dict(count=0, radius=0.1), "count must be a positive integer"),
]


@pytest.mark.parametrize("kwargs, message", BAD, ids=[m for _, m in BAD])
def test_bad_input(kwargs, message):
    with pytest.raises(ValueError) as err:
        M.inclusions(**kwargs)
    assert message in str(err.value) and "\n" not in str(err.value)


def _scene(**mesh):
    return parse_scene({"mesh": {"generator": "inclusions", **mesh},
                        "materials": {"all": {"E": 1.0, "nu": 0.3}},
                        "horizon": {"delta": 0.1}})


def test_scene_schema():
    s = _scene(shape="cylinder", axis="y", radius=0.1, centers=[[0.3, 0, 0.3], [0.7, 0, 0.7]],
               wall_gap=0.05, h=0.3)
    assert s.mesh.kwargs["centers"] == ((0.3, 0.0, 0.3), (0.7, 0.0, 0.7))
    for bad, msg in ((dict(shape="cube"), "mesh.shape: unknown value 'cube'"),
                     (dict(volume_fraction=1.5), "mesh.volume_fraction: invalid value 1.5"),
                     (dict(count=2.5), "mesh.count: wrong type"),
                     (dict(seed=-1), "mesh.seed: invalid value -1"),
                     (dict(centers=[[0, 0]]), "mesh.centers[0]: wrong type"),
                     (dict(fine_width=-0.1), "mesh.fine_width: invalid value -0.1"),
                     (dict(n=4), "mesh.n: unknown key")):
        with pytest.raises(SceneError, match=re.escape(msg)):
            _scene(**bad)


def test_scene_round_trip(tmp_path):
    """The example scene (seconds): a material per subdomain, the corrected variant in a
    region near every sphere, the traction's resultant t · area(xmax) exactly."""
    from nlfem.app.problem import build_mesh, material_fields
    from nlfem.app.run import run

    scene = load_scene(EXAMPLE)
    mesh = build_mesh(scene)
    mid, lam, mu = material_fields(scene, mesh)
    for name in ("inclusion1", "inclusion2"):
        assert np.allclose(mu[mesh.subdomains[name]], 10.0 / 2.6)
    assert np.allclose(mu[mesh.subdomains["matrix"]], 1.0 / 2.6)
    res = run(scene, out_dir=tmp_path, progress=False)
    s = res.summary
    assert s["mesh"]["subdomains"].keys() == {"matrix", "inclusion1", "inclusion2"}
    (load,) = s["loads"]
    assert np.allclose(load["force"], [0.01 * 0.8 * 0.8, 0.0, 0.0], rtol=1e-12, atol=1e-15)
    assert 0 < s["coupling"]["nonlocal_share"] < s["coupling"]["assembled_share"] <= 1
    assert s["solver"]["nonlocal"]["residual"] < 1e-8
    assert 0 < s["errors"]["relative_nonlocal_minus_local"] < 0.2
    assert json.loads((tmp_path / "composite_inclusions.json").read_text())["coupling"]


def test_info_lists_interfaces_and_cost(capsys):
    from nlfem.app.cli import main
    from nlfem.app.problem import build_mesh

    rc = main(["info", str(EXAMPLE), "--json"])      # (info has no --set: the example as is)
    out = capsys.readouterr().out
    assert rc == 0
    info = json.loads(out)
    assert [i["between"] for i in info["interfaces"]] == [["matrix", "inclusion1"],
                                                          ["matrix", "inclusion2"]]
    for i in info["interfaces"]:
        assert i["shape"] == "sphere" and abs(i["radius"] - 0.13) < 1e-9
    assert abs(info["interface"]["curvature_radius"] - 0.13) < 1e-9
    # the share of nonlocal elements: elements with a vertex within 2 delta of Γ (the
    # faceted Γ is within the sagitta s of the spheres: bounds from the exact spheres)
    scene = load_scene(EXAMPLE)
    mesh = build_mesh(scene)
    c = np.array([i["center"] for i in info["interfaces"]])
    gam = FacetInterface(mesh, *M.interface_sides(mesh))
    e = _edges(mesh, gam.facets).max()
    s = 0.13 - np.sqrt(0.13 ** 2 - e ** 2 / 3)
    d = _sphere_distance(mesh.p, c, 0.13)[mesh.t].min(axis=0)
    r = 2 * scene.horizon.delta
    share = info["coupling"]["nonlocal_share"]
    assert np.mean(d < r - s) <= share <= np.mean(d < r + s)
    assert share < info["coupling"]["assembled_share"] <= 1
    main(["info", str(EXAMPLE)])
    text = capsys.readouterr().out
    assert "matrix | inclusion1:" in text and "sphere R = 0.13" in text
    assert "curvature radius ≈ 0.13 (smallest fitted radius)" in text
    assert "of the elements nonlocal" in text and "predicted nonlocal assembly cost" in text
