# ---
# jupyter:
#   jupytext:
#     cell_metadata_filter: tags,-all
#     notebook_metadata_filter: handover,kernelspec,jupytext,-all
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.6
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Reference objects (thesis Fig 3.3 and 3.4)
#
# The ground-truth pose of every object: its reference image, its binary mask, the AprilTag and the
# centre of mass the features are measured from. Parameters come from the profile (`params/`).

# %% tags=["parameters"]
profile = "default"
output_dir = "reports/default/00_reference_objects"
study_dir = "data/synthetic/default"   # the runner injects the profile's resolved study folder
twin_dir = "data/synthetic/default"    # the profile's synthetic twin (None: the profile has none)
objects_dir = None                     # None: the study's objects
assets_dir = None                      # the thesis assets the study was assembled from (thesis-assets profile)
convention = "corrected"
seed = 0
description = ""
study = {}
clustering = {}
classification = {}

# %%
from pathlib import Path
import pandas as pd
from handoverlib import figures
from handoverlib.objects import load_objects
from handoverlib.params import resolve_objects_dir

out = Path(output_dir)
folder = resolve_objects_dir({"objects_dir": objects_dir, "study_dir": study_dir}, profile)
objects = load_objects(folder)
print(f"{len(objects)} objects from {folder}")

# %% [markdown]
# ## Fig 3.3: reference images with mask outline, tag and centre of mass

# %%
fig = figures.plot_reference_objects(objects.values(), show_db_centre=True)
figures.save_figure(fig, out, "fig3_3_reference_objects")
fig

# %% [markdown]
# ## Fig 3.4: binary masks

# %%
fig = figures.plot_masks(objects.values())
figures.save_figure(fig, out, "fig3_4_masks")
fig

# %% [markdown]
# ## Object properties
#
# Areas by both definitions (contour: the thesis's text; bounding box: its code), the diagonal, and
# the centre of mass next to the centre stored in `objects.db` (the thesis's own db measured it on
# the mirrored, unthresholded mask, so there its x is mirrored).

# %%
table = pd.DataFrame([{
    "tag": o.tag_id, "object": o.name,
    "contour_area_px2": o.shape.contour_area, "bbox_area_px2": o.shape.bbox_area,
    "diagonal_px": round(o.shape.diagonal, 1),
    "centre_x": round(o.centre[0], 1), "centre_y": round(o.centre[1], 1),
    "db_centre_x": o.db_centre[0], "db_centre_y": o.db_centre[1],
} for o in objects.values()]).sort_values("tag")
out.mkdir(parents=True, exist_ok=True)
table.to_csv(out / "object_properties.csv", index=False)
table
