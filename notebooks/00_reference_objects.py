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
#     display_name: Python 3 (ipykernel)
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Reference objects (thesis Fig 3.3 and 3.4)
#
# The ground-truth pose of every object: its reference image, its binary mask, the AprilTag and the
# centre of mass the features are measured from. Parameters come from the profile (`params/`).

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
import pandas as pd
from handoverlib.frames import figures
from handoverlib.frames.objects import load_objects
from handoverlib.workflow.notebook import open_section

nb = open_section(profile, "reference_objects", reports_dir=reports_dir, overrides=overrides)
nb.study                                  # the study is generated or assembled when missing
objects = load_objects(nb.profile.objects_dir)
print(f"{len(objects)} objects from {nb.profile.objects_dir}")

# %% [markdown]
# ## Fig 3.3: reference images with mask outline, tag and centre of mass

# %%
fig = figures.plot_reference_objects(objects.values(), show_db_centre=True)
nb.figure("fig3_3_reference_objects", fig)
fig

# %% [markdown]
# ## Fig 3.4: binary masks

# %%
fig = figures.plot_masks(objects.values())
nb.figure("fig3_4_masks", fig)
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
nb.table("object_properties", table, index=False)
table
