"""Your own trimmed shape from a STEP file: read it with its trim and unit, check it, mesh it on its outline.

    python examples/from_step.py [OUTPUT_FOLDER [STEP_FILE [FACE]]]    (default ./gscad-example-out)

Designers trim their surfaces: in Rhino, Alias or CATIA the gridshell is a NURBS patch cut to a plan
outline, maybe with a skylight. gscad reads such a face with its trim: the underlying NURBS surface is
the design surface (its extension the meshing domain), the face's outer loop is where the gridshell
stands (the supports) and each hole a free edge. The file's declared unit is converted to metres
(pass units="mm" | "cm" | "m" | "in" | "ft" to Surface.read when a file declares none or the wrong one).

Without STEP_FILE the script first writes a stand-in as a CAD program would: a vault 24 x 18 m drawn
in millimetres with build123d, trimmed to an elliptic plan with a round skylight, exported with
build123d's defaults (millimetres). Then: the faces of the file, the curvature check of Eq. 2 on the
trimmed face, the domain, the cut by the face's own boundary, a guide search that covers the whole
face, the trimmed net (every node and support inside the face) and the cutting list.
"""

import sys
from pathlib import Path

import build123d as bd
import numpy as np

from gscad import Material, Surface, Tube
from gscad.compass import search_guides
from gscad.fabrication import cutting_list
from gscad.surfaces import curvature_report, cut, extend, list_faces

out = Path(sys.argv[1] if len(sys.argv) > 1 else "gscad-example-out")
out.mkdir(parents=True, exist_ok=True)

if len(sys.argv) > 2:  # your file
    STEP_FILE, FACE = Path(sys.argv[2]), (sys.argv[3] if len(sys.argv) > 3 else None)
    FACE = int(FACE) if FACE is not None and FACE.lstrip("-").isdigit() else FACE
else:  # --------------------------------------------------- stand-in for your CAD export (mm)
    x, y = np.meshgrid(np.linspace(-12.0, 12.0, 9), np.linspace(-9.0, 9.0, 7), indexing="ij")
    vault = Surface.from_points(np.stack([x, y, 6.0 - 0.03 * x ** 2 - 0.05 * y ** 2], -1)).to_face()  # in mm
    plan = bd.extrude(bd.Ellipse(10500, 7500), amount=20000, both=True)  # the outline, projected vertically
    skylight = bd.extrude(bd.Pos(4000, 0) * bd.Circle(1500), amount=20000, both=True)
    STEP_FILE, FACE = out / "trimmed_vault.step", None
    bd.export_step(vault & (plan - skylight), str(STEP_FILE))  # build123d writes millimetres

# --------------------------------------------------------------- read it: faces, trim, unit
for f in list_faces(STEP_FILE):
    print(f"face {f.index} '{f.name}': {f.kind}, {f.area:.1f} m² (trimmed: {f.trimmed}), file unit {f.unit}")
shape = Surface.read(STEP_FILE, face=FACE)
print(f"read {STEP_FILE.name}: {shape}, trim {shape.boundary}")
tube, gfrp = Tube.parse("41.7x3.5"), Material.gfrp()
report = curvature_report(shape, tube, gfrp)  # inside the trim only
print(report.summary())

# --------------------------------------------------------------- domain and the face's own outline
domain = extend(shape, 2.0)
target = cut(domain, shape.boundary)  # the supports are the outer loop, the skylight a free edge
print(f"cut by the face's boundary: {target.area:.1f} m² kept, support outline {target.outline_length:.1f} m")

# --------------------------------------------------------------- guides that cover the whole face
best = search_guides(domain, target, 1.0, tube, gfrp, trials=40, seed=0, max_workers=1)
print(f"guide search: {best.message}")
trimmed = best.grid.trim(target)
inside = target.inside(*trimmed.grid.uv[trimmed.valid].T)
print(f"trimmed net: {len(trimmed.bars)} bars, {int(trimmed.valid.sum())} nodes ({int(inside.sum())} inside the "
      f"face), {len(trimmed.supports)} supports on the outline, {trimmed.total_length:.1f} m of tube, covers "
      f"{100 * best.best['coverage']:.2f} % of the face")
print(f"wrote {trimmed.save_json(out / 'trimmed_grid.json')}")
cl = cutting_list(trimmed, stock=12.0, section=tube, material=gfrp)
t = cl.totals()
print(f"cutting list: {t['bars']} bars, {t['pieces']} pieces, {t['splices']} splices, {t['mass']:.0f} kg of tube")
print(f"wrote {cl.save_csv(out / 'cutting_list.csv')}")
