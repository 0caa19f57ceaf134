"""A trimmed Rhino surface (.3dm): its model units, its trim as the support outline, a net on it.

    python examples/from_rhino.py [OUTPUT_FOLDER [FILE_3DM [UNITS]]]    (default ./gscad-example-out)

Needs the ``rhino`` extra (``pip install -e '.[rhino]'``: rhino3dm). Without FILE_3DM the script reads
the openNURBS example ``v3_Terrain.3dm`` from the project's corpus of real CAD files
(``../shared/corpus/cad/`` beside the repository): a trimmed terrain patch whose file says
millimetres, 69 mm across. gscad reads the model unit and warns that 0.07 m is no gridshell; read as
metres (UNITS "m", the default here) it is a 69 m landform, the scale it was modelled at.

Then: the curvature check inside the trim, the cut by the face's own outline (the trim is the
designer's outline: nothing outside it is meshed), a short guide search, the trimmed net with
every node inside the face, and a figure of the net.
"""
# requires: rhino3dm

import sys
import warnings
from pathlib import Path

from gscad import Material, Surface, Tube
from gscad.compass import plots, search_guides
from gscad.surfaces import curvature_report, cut, extend, list_faces

out = Path(sys.argv[1] if len(sys.argv) > 1 else "gscad-example-out")
out.mkdir(parents=True, exist_ok=True)
corpus = Path(__file__).resolve().parents[2] / "shared" / "corpus" / "cad" / "v3_Terrain.3dm"
FILE = Path(sys.argv[2]) if len(sys.argv) > 2 else corpus
UNITS = sys.argv[3] if len(sys.argv) > 3 else "m"
if not FILE.exists():
    sys.exit(f"no {FILE}: give a .3dm file, e.g. python examples/from_rhino.py out my_surface.3dm mm")

with warnings.catch_warnings(record=True) as said:  # what gscad says of the file's own unit
    warnings.simplefilter("always")
    Surface.read(FILE)
for w in said:
    print(f"as the file says: {w.message}")
for f in list_faces(FILE, units=UNITS):
    print(f"face {f.index}: {f.kind}, {f.area:.1f} m² trimmed, trimmed: {f.trimmed} (file unit {f.declared}, "
          f"read as {f.unit})")

shape = Surface.read(FILE, units=UNITS)
tube, gfrp = Tube.parse("41.7x3.5"), Material.gfrp()
print(curvature_report(shape, tube, gfrp).summary())

domain = extend(shape, 3.0)
target = cut(domain, shape.boundary)  # the trim's outer loop: the supports
print(f"cut by the face's boundary: {target.area:.1f} m² (the untrimmed patch: {shape.area():.1f} m²)")
pitch = 2.5
best = search_guides(domain, target, pitch, tube, gfrp, trials=40, seed=0, max_workers=1, coverage_min=0.95)
print(f"guide search at pitch {pitch} m: {best.message}")
trimmed = best.grid.trim(target)
inside = target.inside(*trimmed.grid.uv[trimmed.valid].T)
print(f"trimmed net: {len(trimmed.bars)} bars, {int(trimmed.valid.sum())} nodes ({int(inside.sum())} inside the "
      f"face), {len(trimmed.supports)} supports, covers {100 * best.best['coverage']:.1f} % of the face")
print(f"wrote {trimmed.save_json(out / 'terrain_net.json')}")
fig = plots.plot_mesh_3d(trimmed).figure
print(f"wrote {plots.save_figure(fig, out / 'terrain_net.png')}")
