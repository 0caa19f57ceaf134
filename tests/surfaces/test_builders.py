"""Surface builders: point grids, control nets, curve networks (Gordon) and boundaries (Coons)."""

from __future__ import annotations

import numpy as np
import pytest
from OCP.GC import GC_MakeSegment
from OCP.Geom import Geom_Circle, Geom_Line, Geom_TrimmedCurve
from OCP.GeomAPI import GeomAPI_ProjectPointOnCurve
from OCP.gp import gp_Ax1, gp_Ax2, gp_Dir, gp_Pnt

from gscad.errors import GeometryError, InputError
from gscad.surfaces import Surface
from gscad.surfaces.builders import from_boundary, from_points, from_poles, from_wireframe, to_bspline_curve


def _grid(nu: int = 7, nv: int = 6) -> tuple[np.ndarray, np.ndarray]:
    return np.meshgrid(np.linspace(0.0, 6.0, nu), np.linspace(0.0, 4.0, nv), indexing="ij")


def _dist_to_curve(points: np.ndarray, curve) -> np.ndarray:
    out = []
    for p in points:
        proj = GeomAPI_ProjectPointOnCurve(gp_Pnt(*map(float, p)), curve)
        out.append(proj.LowerDistance() if proj.NbPoints() else np.inf)
    return np.array(out)


# ------------------------------------------------------------------------------------ from_points
def test_from_points_reproduces_a_plane_exactly():
    # interpolation is linear in the data and reproduces constants, so z = a x + b y + c holds
    # for the interpolant as well (closed form), whatever the chord-length parameters are
    X, Y = _grid()
    srf = from_points(np.stack([X + 0.1 * Y**2, Y, 0.3 * (X + 0.1 * Y**2) - 0.2 * Y + 1.0], -1))
    uu, vv = srf.sample_grid(25, 25)
    P = srf.evaluate(uu, vv)
    assert np.abs(P[..., 2] - (0.3 * P[..., 0] - 0.2 * P[..., 1] + 1.0)).max() < 1e-12


def test_from_points_interpolates_and_approximates():
    X, Y = _grid()
    grid = np.stack([X, Y, np.sin(X / 2) * np.cos(Y / 3)], -1)
    exact = from_points(grid)
    _, q = exact.closest_point(grid)
    assert np.abs(q - grid).max() < 1e-8  # interpolation: every grid point lies on the surface
    approx = from_points(grid, approximate=True, tolerance=1e-2)
    _, q = approx.closest_point(grid)
    assert np.linalg.norm(q - grid, axis=-1).max() <= 1e-2 * 1.01  # within the requested tolerance


@pytest.mark.parametrize("bad, words", [
    (np.zeros((4, 4)), "shape (n, m, 3)"),
    (np.zeros((4, 4, 2)), "shape (n, m, 3)"),
    (np.zeros((1, 5, 3)), "at least 2 x 2"),
    ([[[0, 0, 0], [1, 0, 0]], [[0, 1, 0]]], "every row the same length"),
    ("points", "(n, m, 3)"),
])
def test_from_points_rejects_wrong_shapes(bad, words):
    with pytest.raises(InputError) as info:
        from_points(bad)
    assert words in str(info.value)


def test_from_points_rejects_degenerate_grids():
    X, Y = _grid()
    grid = np.stack([X, Y, 0.1 * X * Y], -1)
    rows = grid.copy()
    rows[3] = rows[2]  # a repeated row
    with pytest.raises(InputError, match="rows 2 and 3 coincide"):
        from_points(rows)
    cols = grid.copy()
    cols[:, 4] = cols[:, 3]  # a repeated column
    with pytest.raises(InputError, match="columns 3 and 4 coincide"):
        from_points(cols)
    one = grid.copy()
    one[2, 2] = one[2, 3]  # one repeated point
    with pytest.raises(InputError, match="distinct consecutive points"):
        from_points(one)
    nan = grid.copy()
    nan[1, 1, 2] = np.nan
    with pytest.raises(InputError, match="1 NaN or infinite"):
        from_points(nan)
    inf = grid.copy()
    inf[0, 0, 0] = np.inf
    with pytest.raises(InputError, match="finite"):
        from_points(inf)
    with pytest.raises(InputError, match="degree 9"):
        from_points(grid, degree=9)
    with pytest.raises(InputError, match="tolerance"):
        from_points(grid, approximate=True, tolerance=0.0)


def test_from_poles_checks_knots_and_weights():
    X, Y = _grid(4, 4)
    poles = np.stack([X, Y, np.zeros_like(X)], -1)
    with pytest.raises(InputError, match="need 8"):
        from_poles(poles, uknots=[0, 0, 0, 1, 1, 1])
    with pytest.raises(InputError, match="non-decreasing"):
        from_poles(poles, uknots=[0, 0, 0, 0, 1, 0.5, 1, 1])
    with pytest.raises(InputError, match="> 0"):
        from_poles(poles, weights=-np.ones((4, 4)))
    with pytest.raises(InputError, match="too few"):
        from_poles(poles, udegree=4)


# --------------------------------------------------------------------------------- from_wireframe
def _bicubic() -> Surface:
    X, Y = _grid(4, 4)
    Z = np.array([[0.0, 0.4, 0.9, 0.2], [0.5, 1.4, 1.1, 0.3], [0.2, 1.2, 1.5, 0.8], [0.0, 0.6, 0.4, 0.1]])
    return from_poles(np.stack([X, Y, Z], -1))


def test_wireframe_reproduces_a_bicubic_patch_from_its_iso_curves():
    # the iso-curves of a bicubic Bezier patch span the Gordon interpolation space, so the Gordon
    # surface of a network of them is the patch itself (up to ocp_gordon's reparametrisation)
    patch = _bicubic()
    occ = patch.occ
    profiles = [occ.UIso(u) for u in (0.0, 0.3, 0.7, 1.0)]
    gordon = from_wireframe(profiles, [occ.VIso(v) for v in (0.0, 0.5, 1.0)])
    uu, vv = gordon.sample_grid(21, 21)
    pts = gordon.evaluate(uu, vv)
    _, near = patch.closest_point(pts)
    assert np.linalg.norm(pts - near, axis=-1).max() < 1e-7
    # u runs along the profiles (the patch's v), v along the guides
    assert np.abs(gordon.evaluate(uu, vv) - patch.evaluate(vv, uu)).max() < 1e-7


def _cylinder_network(radius: float = 3.0):
    """Arcs of the cylinder y² + z² = R² at x = const (profiles) and its rulings (guides)."""
    angles = (0.2, 0.9, 1.6, 2.4)

    def arc(x):
        circle = Geom_Circle(gp_Ax2(gp_Pnt(x, 0, 0), gp_Dir(1, 0, 0), gp_Dir(0, 1, 0)), radius)
        return Geom_TrimmedCurve(circle, angles[0], angles[-1])

    profiles = [arc(x) for x in (0.0, 2.0, 4.5, 6.0)]
    guides = [np.array([[x, radius * np.cos(t), radius * np.sin(t)] for x in (0.0, 3.0, 6.0)])
              for t in angles]
    return profiles, guides


def test_wireframe_of_a_cylinder_network_is_the_cylinder():
    # Gordon = profile skin + guide skin - tensor product; with straight rulings the last two cancel,
    # leaving the skin of identical circles: the cylinder (radius R, closed form), within tolerance
    profiles, guides = _cylinder_network(3.0)
    srf = from_wireframe(profiles, guides, tolerance=3e-4)
    uu, vv = srf.sample_grid(31, 31)
    P = srf.evaluate(uu, vv)
    assert np.abs(np.hypot(P[..., 1], P[..., 2]) - 3.0).max() < 3e-4
    # the network curves lie on the surface
    for g in guides:
        _, q = srf.closest_point(g)
        assert np.abs(q - g).max() < 3e-4


def test_wireframe_accepts_edges_and_wires_like_build123d():
    import build123d as bd
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeEdge

    patch = _bicubic()
    occ = patch.occ
    prof = [occ.UIso(u) for u in (0.0, 0.4, 1.0)]
    gui = [occ.VIso(v) for v in (0.0, 0.5, 1.0)]
    ref = from_wireframe(prof, gui)
    edges_p = [bd.Edge(BRepBuilderAPI_MakeEdge(c).Edge()) for c in prof]
    edges_g = [bd.Edge(BRepBuilderAPI_MakeEdge(c).Edge()) for c in gui]
    # the middle guide as a wire of two edges
    mid = gui[1]
    t0, t1 = mid.FirstParameter(), mid.LastParameter()
    halves = [bd.Edge(BRepBuilderAPI_MakeEdge(mid, t0, 0.5 * (t0 + t1)).Edge()),
              bd.Edge(BRepBuilderAPI_MakeEdge(mid, 0.5 * (t0 + t1), t1).Edge())]
    wire_g = [edges_g[0], bd.Wire(halves), edges_g[2]]
    uu, vv = ref.sample_grid(11, 11)
    from_edges = from_wireframe(edges_p, edges_g, unit="m")  # edges drawn in metres (build123d's default: mm)
    assert np.abs(from_edges.evaluate(uu, vv) - ref.evaluate(uu, vv)).max() < 1e-9
    # the same network drawn in millimetres, read with the default for build123d shapes (mm)
    def mm_edge(c):
        c = c.Copy()
        c.Scale(gp_Pnt(0, 0, 0), 1000.0)
        return bd.Edge(BRepBuilderAPI_MakeEdge(c).Edge())

    in_mm = from_wireframe([mm_edge(c) for c in prof], [mm_edge(c) for c in gui])
    assert np.abs(in_mm.evaluate(uu, vv) - ref.evaluate(uu, vv)).max() < 1e-9
    from_wire = from_wireframe(edges_p, wire_g, unit="m")
    _, near = ref.closest_point(from_wire.evaluate(uu, vv))
    assert np.abs(near - from_wire.evaluate(uu, vv)).max() < 1e-6
    # build123d's own Gordon face of the same edges is the same surface (independent wrapper)
    face = bd.Face.make_gordon_surface(edges_p, edges_g)
    assert np.abs(Surface.from_face(face, unit="m").evaluate(uu, vv) - ref.evaluate(uu, vv)).max() < 1e-9


def test_wireframe_errors_name_the_curves():
    profiles, guides = _cylinder_network()
    moved = [g.copy() for g in guides]
    moved[2] = moved[2] + [0.0, 0.0, 0.5]  # lifted off every profile
    with pytest.raises(GeometryError, match=r"profile \d and guide 2 do not meet"):
        from_wireframe(profiles, moved)
    long = [g.copy() for g in guides]
    long[1][0, 0] = -1.0  # overshoots the outline profile at x = 0 by 1 m
    with pytest.raises(GeometryError, match="start of guide 1 lies 1 m from every profile"):
        from_wireframe(profiles, long)
    with pytest.raises(InputError, match="at least 2 profiles"):
        from_wireframe(profiles[:1], guides)
    with pytest.raises(InputError, match=r"guide 0 must be an \(n, 3\) array"):
        from_wireframe(profiles, [np.zeros((4, 2))] + guides[1:])
    with pytest.raises(InputError, match="NaN"):
        from_wireframe(profiles, [np.array([[0, 0, np.nan], [1, 1, 1]])] + guides[1:])
    with pytest.raises(InputError, match="unbounded"):
        from_wireframe(profiles, [Geom_Line(gp_Ax1(gp_Pnt(0, 0, 0), gp_Dir(1, 0, 0)))] + guides[1:])
    with pytest.raises(InputError, match="tolerance"):
        from_wireframe(profiles, guides, tolerance=0.0)
    with pytest.raises(InputError, match="coincide"):
        to_bspline_curve([[0, 0, 0], [0, 0, 0], [1, 0, 0]])


# ---------------------------------------------------------------------------------- from_boundary
def _hypar_sides():
    P = lambda x, y: gp_Pnt(x, y, x * y)  # noqa: E731
    return [GC_MakeSegment(P(0, 0), P(1, 0)).Value(), GC_MakeSegment(P(1, 1), P(1, 0)).Value(),
            GC_MakeSegment(P(0, 1), P(1, 1)).Value(), GC_MakeSegment(P(0, 0), P(0, 1)).Value()]


def test_boundary_coons_of_straight_sides_matches_the_hermite_blend():
    # GeomFill's Coons style blends with f(t) = 3t² - 2t³ (OCC docs). For the sides of the unit hypar
    # z = xy the closed form is x = a, y = b, z = a f(b) + b f(a) - f(a) f(b) (a, b normalised u, v).
    # The degree-1 sides (2 poles) also check the degree raise GeomFill needs (>= 4 poles).
    srf = from_boundary(_hypar_sides())
    u0, u1, v0, v1 = srf.bounds
    uu, vv = srf.sample_grid(9, 9)
    P = srf.evaluate(uu, vv)
    a, b = (uu - u0) / (u1 - u0), (vv - v0) / (v1 - v0)
    f = lambda t: 3 * t**2 - 2 * t**3  # noqa: E731
    assert np.abs(P[..., 0] - a).max() < 1e-12
    assert np.abs(P[..., 1] - b).max() < 1e-12
    assert np.abs(P[..., 2] - (a * f(b) + b * f(a) - f(a) * f(b))).max() < 1e-12


def test_boundary_reproduces_the_curves_in_any_order():
    xs = np.linspace(0.0, 6.0, 7)
    ys = np.linspace(0.0, 4.0, 5)
    sides = [np.stack([xs, 0 * xs, np.sin(np.pi * xs / 6)], -1),
             np.stack([6 + 0 * ys, ys, 0.3 * np.sin(np.pi * ys / 4)], -1),
             np.stack([xs, 4 + 0 * xs, 0.5 * np.sin(np.pi * xs / 6)], -1),
             np.stack([0 * ys, ys, 0 * ys], -1)]
    srf = from_boundary(sides)
    curves = [to_bspline_curve(s) for s in sides]
    u0, u1, v0, v1 = srf.bounds
    t = np.linspace(0, 1, 15)
    edges = [srf.evaluate(u0 + t * (u1 - u0), v0), srf.evaluate(u1, v0 + t * (v1 - v0)),
             srf.evaluate(u0 + t * (u1 - u0), v1), srf.evaluate(u0, v0 + t * (v1 - v0))]
    for e in edges:  # each boundary iso-curve lies on one of the input curves
        assert min(_dist_to_curve(e, c).max() for c in curves) < 1e-9
    # shuffled and reversed: the same surface (every point of one lies on the other)
    other = from_boundary([sides[2][::-1], sides[0], sides[3][::-1], sides[1]])
    uu, vv = other.sample_grid(9, 9)
    pts = other.evaluate(uu, vv)
    _, near = srf.closest_point(pts)
    assert np.abs(pts - near).max() < 1e-9


def test_boundary_errors():
    sides = _hypar_sides()
    with pytest.raises(InputError, match="exactly 4 curves"):
        from_boundary(sides[:3])
    gap = sides[:3] + [np.array([[0.0, 0.0, 0.0], [0.0, 0.9, 0.0]])]  # stops 0.1 m short
    with pytest.raises(GeometryError, match="closed loop"):
        from_boundary(gap)
    loop = sides[:3] + [np.array([[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 0.0]])]
    with pytest.raises(InputError, match="closed or has zero length"):
        from_boundary(loop)
    with pytest.raises(InputError, match="list of 4 curves"):
        from_boundary(3)
