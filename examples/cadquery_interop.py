"""cadquery in, cadquery out: mesh a cadquery surface and get the gridshell back as a cadquery Assembly.

    python examples/cadquery_interop.py [OUTPUT_FOLDER]      (default ./gscad-example-out)

Needs cadquery (``pip install 'gscad[cadquery]'``; cadquery 2.x runs on OCP 7.9, so in an
environment of its own, next to build123d 0.12).

A waisted vault, 16 m long, drawn in cadquery, in millimetres (cadquery's convention), as
``Face.makeSplineApprox`` through a grid of points (circular arches whose span narrows from 12 m at the
ends to 10 m in the middle while their height drops from 5 m to 4 m: a saddle). ``Surface.from_face``
turns it into a gscad Surface in metres (it reads cadquery shapes as millimetres; pass ``unit="m"``
for a face drawn in metres); the script checks its curvature (Eq. 2), extends its two ground sides by
1.5 m, cuts them at z = 0, meshes it with the compass method (pitch 1 m), puts the tubes on their two
layers (68 mm apart) and returns a cadquery ``Assembly`` in millimetres again (sub-assemblies per bar
family, named and coloured tubes, the supports), which cadquery writes to STEP with its default unit.
"""
# requires: cadquery

import sys
from pathlib import Path

import cadquery as cq
import numpy as np

from gscad import Material, Surface, Tube
from gscad.compass import GuideCurves, compass_mesh, metrics
from gscad.fabrication import fabricate
from gscad.surfaces import Plane, curvature_report, cut, extend

out = Path(sys.argv[1] if len(sys.argv) > 1 else "gscad-example-out")
out.mkdir(parents=True, exist_ok=True)

# ------------------------------------------------------------------------------- the cadquery surface
rows = []
for x in np.linspace(-8000.0, 8000.0, 9):  # one arch every 2000 mm along the vault
    half_span = 6000.0 - 1000.0 * (1 - (x / 8000.0) ** 2)  # 6 m at the ends, 5 m in the middle
    height = 5000.0 - 1000.0 * (1 - (x / 8000.0) ** 2)  # 5 m at the ends, 4 m in the middle
    radius = (half_span**2 + height**2) / (2 * height)  # circular arch through (±half_span, 0), (0, height)
    y = np.linspace(-half_span, half_span, 9)
    z = height - radius + np.sqrt(radius**2 - y**2)
    rows.append([cq.Vector(x, yk, zk) for yk, zk in zip(y, z)])
face = cq.Face.makeSplineApprox(rows, tol=0.1)  # 0.1 mm
print(f"cadquery face: area {face.Area() / 1e6:.1f} m² (drawn in mm)")

# ------------------------------------------------------------------------------- gscad
tube = Tube.parse("41.7x3.5")
gfrp = Material.gfrp()
shape = Surface.from_face(face)  # cadquery's millimetres → gscad's metres
print(f"gscad surface: {shape.size:.2f} m across (the diagonal of its control net's box)")
print(curvature_report(shape, tube, gfrp).summary())

# u runs along the vault, v across it: v = 0 and v = 1 are the ground lines (see shape.evaluate(0.5, 0))
domain = extend(shape, 1.5, sides=("vmin", "vmax"))
ground = cut(domain, Plane(z=0.0), keep="largest")
u0, u1, v0, v1 = domain.bounds
guides = GuideCurves.geodesic(domain, ((u0 + u1) / 2, (v0 + v1) / 2), angle=0.0)
grid = compass_mesh(domain, guides, pitch=1.0)
trimmed = grid.trim(ground)
net = metrics.report(grid, tube, gfrp, target=ground)
bars = metrics.bar_curvature(grid, tube, gfrp)  # (2, ni, nj) per family and node; keep the trimmed nodes
print(f"compass net: {len(trimmed.bars)} bars, {int(trimmed.valid.sum())} nodes, {len(trimmed.supports)} "
      f"supports, {trimmed.total_length:.1f} m of tube; covers {100 * net.coverage:.1f} % of the shape; "
      f"bar utilisation (Eq. 3) up to {np.nanmax(bars.utilisation[:, trimmed.valid]):.2f}")

fab = fabricate(trimmed, stock=12.0, layer_offset=0.068, section=tube, material=gfrp)
t = fab.cutting.totals()
print(f"cutting list: {t['pieces']} pieces of 12 m stock at most, {t['splices']} splices, "
      f"{t['connectors']} connectors")
fab.cutting.save_csv(out / "cutting_list.csv")

# ------------------------------------------------------------------------------- back to cadquery
assy = fab.to_cadquery()  # cq.Assembly "gridshell": family_0, family_1, supports; in mm (unit="m" for metres)
for sub in assy.children:
    print(f"  {sub.name}: {len(sub.children)} parts")
assy.export(str(out / "gridshell.step"), exportType="STEP")  # cadquery writes millimetres: the right size
shape.write(out / "shape.step")  # the surface alone (gscad writes millimetres, converted from metres)
print(f"wrote {out / 'gridshell.step'}, {out / 'shape.step'} and {out / 'cutting_list.csv'}")
