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
# # Cluster explorer
#
# Pick the features, scaling, PCA components, clusterer, k and objects on the left; the curves, the
# heat map, the scatter and the class settings drawn on the objects update together. Click a point
# of the scatter to see its frame and the grasp the extraction found. The k-means sweep of each
# choice of features, scaling, components and objects is computed once, so moving k answers from
# memory. Run it in JupyterLab (`make lab`); under papermill it saves the view at the profile's k.

# %% tags=["parameters"]
profile = "default"
output_dir = "reports/default/05_explore_clusters"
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
import time
from handoverlib import figures
from handoverlib.explorer import ClusterExplorer, ExplorerApp, ExplorerSettings, cached_sources
from handoverlib.extraction import skin_ranges
from handoverlib.params import clustering_settings
from handoverlib.pipeline import study_extraction
from handoverlib.study import Study

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
extraction = study_extraction(study, profile, convention)
chosen = clustering_settings({"clustering": clustering})
explorer = ClusterExplorer(extraction.samples, k_range=chosen["k_range"], n_init=chosen["n_init"],
                           rule=chosen["rule"], convention=convention)
n_components = chosen["n_components"] if isinstance(chosen["n_components"], int) else 3
app = ExplorerApp(explorer, objects={o.name: o for o in study.objects.values()}, study=study,
                  skin=skin_ranges(extraction.skin), settings=ExplorerSettings(n_components=n_components),
                  sources=cached_sources(), source=profile)   # "study": the other profiles already extracted
app.widget

# %% [markdown]
# ## The view at the profile's k, saved for the report; and how fast a new k answers

# %%
view = app.view
fig = figures.plot_heat_map(view.heat, view.assignment, title=f"Explorer: k = {view.settings.k}, {view.settings.clusterer}")
figures.save_figure(fig, out, "explorer")
started = time.perf_counter()
swept = [int(k) for k in view.sweep["k"] if k != view.settings.k]
explorer.view(ExplorerSettings(n_components=n_components, k=min(swept, key=lambda k: abs(k - view.settings.k))))
print(f"{len(explorer.samples)} samples: a new k answered in {time.perf_counter() - started:.3f} s (sweep cached)")
fig
