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
# # Cluster explorer
#
# Pick the features, scaling, PCA components, clusterer, k and objects on the left; the curves, the
# heat map, the scatter and the class settings drawn on the objects update together. Click a point
# of the scatter to see its frame and the grasp the extraction found. The k-means sweep of each
# choice of features, scaling, components and objects is computed once, so moving k answers from
# memory. Run it in JupyterLab (`make lab`); under papermill it saves the view at the profile's k.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
import time
from handoverlib.clustering import figures
from handoverlib.clustering.explorer import ClusterExplorer, ExplorerConfig
from handoverlib.study.extraction import skin_ranges
from handoverlib.workflow.explorer_app import ExplorerApp
from handoverlib.workflow.notebook import open_section

nb = open_section(profile, "explore_clusters", reports_dir=reports_dir, overrides=overrides)
study = nb.study
extraction = nb.extraction()
chosen = nb.settings.clustering
explorer = ClusterExplorer(extraction.samples, k_range=chosen.k_range, n_init=chosen.n_init,
                           rule=chosen.rule, convention=nb.settings.convention)
n_components = chosen.n_components if isinstance(chosen.n_components, int) else 3
app = ExplorerApp(explorer, objects={o.name: o for o in study.objects.values()}, study=study,
                  skin=skin_ranges(extraction.skin), settings=ExplorerConfig(n_components=n_components),
                  workspace=nb.workspace, source=nb.profile.name)   # "study": the other profiles already extracted
app.widget

# %% [markdown]
# ## The view at the profile's k, saved for the report; and how fast a new k answers

# %%
view = app.view
fig = figures.plot_heat_map(view.heat, view.assignment, title=f"Explorer: k = {view.settings.k}, {view.settings.clusterer}")
nb.figure("explorer", fig)
swept = [int(k) for k in view.sweep["k"] if k != view.settings.k]
if swept:                                 # a sweep of one k has no other to move to
    started = time.perf_counter()
    explorer.view(ExplorerConfig(n_components=n_components, k=min(swept, key=lambda k: abs(k - view.settings.k))))
    print(f"{len(explorer.samples)} samples: a new k answered in {time.perf_counter() - started:.3f} s (sweep cached)")
fig
