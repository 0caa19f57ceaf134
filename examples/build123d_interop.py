"""build123d in, build123d out: mesh a Gordon surface drawn in build123d and export the gridshell as STEP.

    python examples/build123d_interop.py [OUTPUT_FOLDER]      (default ./gscad-example-out)

A pavilion 14 x 12 m is drawn the build123d way, in millimetres (build123d's convention): three
arches across it (the middle one 5 m high, the open ends 3.5 m) and three long curves (the two ground
lines and the ridge), joined by ``Face.make_gordon_surface``. ``Surface.from_face`` turns the Face
into a gscad Surface in metres (it reads build123d shapes as millimetres; pass ``unit="m"`` for a
face drawn in metres); the script extends its ground sides by 1.5 m, cuts it by the ground plane,
meshes it with the compass method (pitch 1 m) and gives back build123d objects, in millimetres again:
the trimmed grid's bars as edges (``TrimmedGrid.to_build123d``) and the gridshell's tubes as labelled
solids on their two layers (``Fabrication.to_build123d``), written with build123d's own
``export_step`` and its default unit (mm).

To look at the result in VS Code with ocp_vscode (``pip install ocp_vscode``), add::

    from ocp_vscode import show
    show(face, grid_edges, gridshell, names=["shape", "bars", "gridshell"])
"""

import sys
from pathlib import Path

import build123d as bd

from gscad import Material, Surface, Tube
from gscad.compass import GuideCurves, compass_mesh, metrics
from gscad.fabrication import fabricate
from gscad.surfaces import Plane, curvature_report, cut, extend

out = Path(sys.argv[1] if len(sys.argv) > 1 else "gscad-example-out")
out.mkdir(parents=True, exist_ok=True)


def arch(x: float, height: float) -> bd.Edge:
    """An arch across the pavilion at x (mm), from the ground at y = -6000 to y = +6000 mm."""
    return bd.Edge.make_three_point_arc((x, -6000, 0), (x, 0, height), (x, 6000, 0))


profiles = [arch(-7000, 3500), arch(0, 5000), arch(7000, 3500)]
guides = [
    bd.Edge.make_line((-7000, -6000, 0), (7000, -6000, 0)),  # ground line
    bd.Edge.make_spline([(-7000, 0, 3500), (0, 0, 5000), (7000, 0, 3500)]),  # ridge
    bd.Edge.make_line((-7000, 6000, 0), (7000, 6000, 0)),  # ground line
]
face = bd.Face.make_gordon_surface(profiles, guides)
print(f"build123d face: area {face.area / 1e6:.1f} m² (drawn in mm)")

tube = Tube.parse("41.7x3.5")
gfrp = Material.gfrp()
shape = Surface.from_face(face)  # build123d's millimetres → gscad's metres
print(f"gscad surface: {shape.size:.2f} m across (the diagonal of its control net's box)")
print(curvature_report(shape, tube, gfrp).summary())

# u runs along the arches (u = 0 and 1 are the ground lines; check with shape.evaluate(0, 0.5)):
# extend those two sides by 1.5 m so that they pass below z = 0; the open ends stay as drawn, so the
# net stops a little short of their lower corners (extend all four sides to cover those too)
domain = extend(shape, 1.5, sides=("umin", "umax"))
ground = cut(domain, Plane(z=0.0), keep="largest")
u0, u1, v0, v1 = domain.bounds
guide_curves = GuideCurves.geodesic(domain, ((u0 + u1) / 2, (v0 + v1) / 2), angle=0.0)
grid = compass_mesh(domain, guide_curves, pitch=1.0)
trimmed = grid.trim(ground)
net = metrics.report(grid, tube, gfrp, target=shape)
print(f"compass net: {len(trimmed.bars)} bars, {int(trimmed.valid.sum())} nodes, {len(trimmed.supports)} "
      f"supports, {trimmed.total_length:.1f} m; covers {100 * net.coverage:.1f} % of the shape")

# back to build123d, in millimetres (pass unit="m" to get metres)
grid_edges = trimmed.to_build123d()  # Compound: family_0, family_1 (labelled edges), supports (vertices)
fab = fabricate(trimmed, stock=12.0, layer_offset=0.068, section=tube, material=gfrp)
gridshell = fab.to_build123d()  # Compound of labelled, coloured tube solids on their two layers
for child in gridshell.children:
    print(f"  {child.label}: {len(child.children)} shapes")
print(f"tube volume {gridshell.volume * 1e-6:.1f} litres")  # mm³ → litres
box = gridshell.bounding_box()
print(f"gridshell {box.size.X / 1000:.2f} x {box.size.Y / 1000:.2f} x {box.size.Z / 1000:.2f} m")

# build123d's export_step writes millimetres by default: the shapes are in mm, so the files are right
bd.export_step(face, str(out / "shape.step"))
bd.export_step(grid_edges, str(out / "bars.step"))
bd.export_step(gridshell, str(out / "gridshell.step"))
for name in ("shape.step", "bars.step", "gridshell.step"):
    print(f"wrote {out / name}")
