"""Interface geometry: planes, spheres, level sets and facet interfaces (exact truths)."""
import numpy as np
import pytest

import nlfem
from nlfem.interface.geometry import FacetInterface, LevelSet, Sphere
from nlfem.app.meshes import box_interface

RNG = np.random.default_rng(0)


def test_plane_api_unchanged():
    p = nlfem.Plane((0, 0, 2.0), (0, 0, 0.5))
    assert p.normal == (0.0, 0.0, 1.0) and p.constant_normal
    x = np.array([[0.0, 1.0], [0.0, 2.0], [0.25, 1.0]])
    np.testing.assert_allclose(p.signed_distance(x), [-0.25, 0.5])
    np.testing.assert_array_equal(p.side(x), [False, True])
    np.testing.assert_array_equal(p.in_band(x, 0.3), [True, False])
    with pytest.raises(ValueError, match="non-zero"):
        nlfem.Plane((0, 0, 0))


def test_sphere_exact_distance_and_normal():
    s = Sphere((0.5, 0.5, 0.5), 0.25)
    x = RNG.uniform(0, 1, (3, 50))
    r = np.linalg.norm(x - 0.5, axis=0)
    np.testing.assert_allclose(s.signed_distance(x), r - 0.25, atol=1e-15)
    np.testing.assert_allclose(s.normal_at(x), (x - 0.5) / r, atol=1e-15)
    inv = Sphere((0.5, 0.5, 0.5), 0.25, inside="plus")
    np.testing.assert_allclose(inv.signed_distance(x), 0.25 - r, atol=1e-15)
    with pytest.raises(ValueError, match="radius"):
        Sphere((0, 0, 0), 0.0)


def test_level_set_distance_first_order_and_zero_gradient_error():
    ls = LevelSet(lambda x: (x ** 2).sum(axis=0) - 1.0)   # |x|² − 1, |∇φ| = 2|x|
    x = np.array([[1.01, 0.0, 0.0], [0.0, 0.0, 0.99]]).T
    d = ls.signed_distance(x)
    np.testing.assert_allclose(d, [0.01, -0.01], atol=2e-4)   # φ/|∇φ| is first order
    np.testing.assert_allclose(ls.normal_at(x), [[1, 0], [0, 0], [0, 1]], atol=1e-8)
    plane_ls = LevelSet(lambda x: 2 * (x[0] - 0.3), grad=lambda x: np.stack(
        [2 + 0 * x[0], 0 * x[0], 0 * x[0]]))
    np.testing.assert_allclose(plane_ls.signed_distance(x), x[0] - 0.3, atol=1e-15)
    flat = LevelSet(lambda x: 0 * x[0] + 1.0)
    with pytest.raises(ValueError, match="gradient vanishes"):
        flat.normal_at(x)


def test_facet_interface_matches_plane():
    mesh = box_interface(4, size=(2.0, 1.0, 1.0))          # Γ: x = 1, minus below
    fi = FacetInterface(mesh)
    x = RNG.uniform([0, 0.1, 0.1], [2, 0.9, 0.9], (50, 3)).T
    np.testing.assert_allclose(fi.signed_distance(x), x[0] - 1.0, atol=1e-13)
    np.testing.assert_allclose(fi.normal_at(x), np.broadcast_to([[1], [0], [0]], x.shape),
                               atol=1e-12)
    # outside the lateral extent of Γ the distance is to the edge of the facet set
    far = np.array([[1.5], [2.0], [0.5]])
    np.testing.assert_allclose(fi.signed_distance(far), [np.hypot(0.5, 1.0)], atol=1e-13)
    np.testing.assert_array_equal(fi.in_band(x, 0.2), np.abs(x[0] - 1) < 0.2)


def test_facet_interface_sphere_mesh_against_exact_sphere():
    pytest.importorskip("gmsh")
    from nlfem.app.meshes import sphere_inclusion
    mesh = sphere_inclusion(h=0.12, radius=0.3)
    fi = FacetInterface(mesh, minus="inclusion", plus="matrix")
    x = RNG.uniform(0.2, 0.8, (3, 200))
    exact = np.linalg.norm(x - 0.5, axis=0) - 0.3
    d = fi.signed_distance(x)
    # chordal error of the facets is O(h²/R)
    assert np.abs(d - exact).max() < 0.12 ** 2 / 0.3
    assert np.all(np.sign(d[np.abs(exact) > 0.03]) == np.sign(exact[np.abs(exact) > 0.03]))
    n = fi.normal_at(x)
    ok = np.abs(exact) > 0.03
    cosang = np.einsum("in,in->n", n[:, ok], (x[:, ok] - 0.5) / np.linalg.norm(x[:, ok] - 0.5, axis=0))
    # faceted Γ: closest-point normals follow the facets, not the smooth sphere
    assert np.median(cosang) > 0.99 and np.quantile(cosang, 0.05) > 0.9


def test_facet_interface_errors():
    mesh = box_interface(2)
    with pytest.raises(ValueError, match="unknown subdomain"):
        FacetInterface(mesh, minus="nope", plus="plus")
    import skfem
    plain = skfem.MeshTet.init_tensor(*[np.linspace(0, 1, 3)] * 3)
    with pytest.raises(ValueError, match="subdomains"):
        FacetInterface(plain)
    # two subdomains that do not touch: the interface misses the mesh
    c = plain.p[:, plain.t].mean(axis=1)
    m2 = plain.with_subdomains({"a": np.flatnonzero(c[0] < 0.2), "b": np.flatnonzero(c[0] > 0.8)})
    with pytest.raises(ValueError, match="misses the mesh"):
        FacetInterface(m2, minus="a", plus="b")


def test_facet_interface_cutoff_and_vertex_cache():
    """``FacetInterface(..., cutoff=c)``: the same exact signed distances and normals within
    c, ±inf beyond it with the exact side (the mesh's vertices: from their elements; other
    points: from the nearest facet), and the vertex array measured once per object."""
    import skfem
    from nlfem.interface.geometry import FacetInterface
    g1 = np.linspace(0, 1, 9)
    mesh = skfem.MeshTet.init_tensor(g1, g1, g1)
    c = mesh.p[:, mesh.t].mean(axis=1)
    inner = np.flatnonzero((np.abs(c - 0.5) < 0.25).all(axis=0))      # a cube inclusion
    mesh = mesh.with_subdomains({"matrix": np.setdiff1d(np.arange(mesh.t.shape[1]), inner),
                                 "inclusion": inner})
    exact = FacetInterface(mesh, "matrix", "inclusion")
    cut = FacetInterface(mesh, "matrix", "inclusion", cutoff=0.2)
    d0, d1 = exact.signed_distance(mesh.p), cut.signed_distance(mesh.p)
    w = np.abs(d0) <= 0.2
    assert w.any() and (~w).any()
    assert np.array_equal(d0[w], d1[w])
    assert np.all(np.isinf(d1[~w])) and np.array_equal(np.sign(d0[~w]), np.sign(d1[~w]))
    assert np.array_equal(exact.normal_at(mesh.p)[:, w], cut.normal_at(mesh.p)[:, w])
    assert cut.signed_distance(mesh.p) is not d1 and np.array_equal(cut.signed_distance(mesh.p), d1)
    assert cut._query(mesh.p) is cut._query(mesh.p)                       # cached
    x = np.random.default_rng(0).uniform(-0.2, 1.2, (3, 500))
    a, b = exact.signed_distance(x), cut.signed_distance(x)
    far = np.abs(a) > 0.2
    assert np.array_equal(a[~far], b[~far]) and np.array_equal(np.sign(a[far]), np.sign(b[far]))
    with pytest.raises(ValueError, match="cutoff must be"):
        FacetInterface(mesh, "matrix", "inclusion", cutoff=0.0)
