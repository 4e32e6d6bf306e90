"""Write the notebooks of notebooks/ from the cell sources below (outputs stay out of git).

Run ``python tools/make_notebooks.py`` after editing a notebook's cells here; editing the
notebook in JupyterLab and saving it without outputs works too (``make strip``).
"""
from pathlib import Path

import nbformat

ROOT = Path(__file__).resolve().parent.parent / "notebooks"


def notebook(cells: list[tuple[str, str]]) -> nbformat.NotebookNode:
    nb = nbformat.v4.new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    for kind, source in cells:
        if kind == "md":
            nb.cells.append(nbformat.v4.new_markdown_cell(source.strip()))
        else:
            cell = nbformat.v4.new_code_cell(source.strip())
            if kind == "parameters":
                cell.metadata["tags"] = ["parameters"]
            nb.cells.append(cell)
    return nb


REFERENCE_OBJECTS = [
    ("md", """
# Reference objects (thesis Fig 3.3 and 3.4)

The ground-truth pose of every object: its reference image, its binary mask, the AprilTag and the
centre of mass the features are measured from. Parameters come from the profile (`params/`)."""),
    ("parameters", """
profile = "default"
output_dir = "reports/default/00_reference_objects"
objects_dir = None          # None: the thesis's published objects
convention = "corrected"
seed = 0
description = \"\""""),
    ("code", """
from pathlib import Path
import pandas as pd
from handoverlib import figures
from handoverlib.objects import load_objects
from handoverlib.params import resolve_objects_dir

out = Path(output_dir)
objects = load_objects(resolve_objects_dir({"objects_dir": objects_dir}))
print(f"{len(objects)} objects from {resolve_objects_dir({'objects_dir': objects_dir})}")"""),
    ("md", "## Fig 3.3: reference images with mask outline, tag and centre of mass"),
    ("code", """
fig = figures.plot_reference_objects(objects.values(), show_db_centre=True)
figures.save_figure(fig, out, "fig3_3_reference_objects")
fig"""),
    ("md", "## Fig 3.4: binary masks"),
    ("code", """
fig = figures.plot_masks(objects.values())
figures.save_figure(fig, out, "fig3_4_masks")
fig"""),
    ("md", """
## Object properties

Areas by both definitions (contour: the thesis's text; bounding box: its code), the diagonal, and
the centre of mass next to the centre stored in `objects.db` (the thesis's db measured it on the
mirrored mask, so its x is mirrored)."""),
    ("code", """
table = pd.DataFrame([{
    "tag": o.tag_id, "object": o.name,
    "contour_area_px2": o.shape.contour_area, "bbox_area_px2": o.shape.bbox_area,
    "diagonal_px": round(o.shape.diagonal, 1),
    "centre_x": round(o.centre[0], 1), "centre_y": round(o.centre[1], 1),
    "db_centre_x": o.db_centre[0], "db_centre_y": o.db_centre[1],
} for o in objects.values()]).sort_values("tag")
out.mkdir(parents=True, exist_ok=True)
table.to_csv(out / "object_properties.csv", index=False)
table"""),
]

if __name__ == "__main__":
    ROOT.mkdir(exist_ok=True)
    nbformat.write(notebook(REFERENCE_OBJECTS), ROOT / "00_reference_objects.ipynb")
