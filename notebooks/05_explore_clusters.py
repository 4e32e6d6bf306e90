# ---
# jupyter:
#   handover:
#     reads:
#     - observation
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
# How the recorded handovers group, and the handover setting of each group. Each point of the
# scatter is one sample: a frame in which the giver holds the object out, placed by its features
# in PCA space and coloured by its cluster.
#
# - **On the left**, choose the study, the features, whether to standardise them, how many PCA
#   components to keep, the clusterer, the number of clusters k and the objects. Every view
#   follows each change; the line below the controls counts the samples and gives the automatic
#   choice of k (elbow and silhouette).
# - **The curves** are the k-means inertia and mean silhouette for each k, the chosen k marked.
# - **The heat map** counts each object's samples in each cluster; the boxed cell is the cluster
#   the object is given to.
# - **The scatter**: hover over a point to see its object, session and frame; click it to see that
#   frame beside the scatter, with the grasp found in it. "scatter: 3-D" draws three components.
# - **The class settings**: each cluster's mean handover setting, drawn on its objects and listed
#   below.
#
# A new k answers at once; new features, scaling, components or objects take a moment longer
# (their k-means sweep is computed once, then kept).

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

# quiet: the log goes to <reports>/<profile>/explore_clusters/log.txt, not onto the page
nb = open_section(profile, "explore_clusters", reports_dir=reports_dir, overrides=overrides, quiet=True)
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

# %% tags=["report-only"]
# For the report: the heat map at the profile's k (explorer.png), and how fast a new k answers from
# the cached sweep (in log.txt). Tagged report-only: the page (`make explore`) leaves this cell out;
# here and under papermill it runs and shows nothing.
view = app.view
nb.figure("explorer", figures.plot_heat_map(view.heat, view.assignment,
                                            title=f"Explorer: k = {view.settings.k}, {view.settings.clusterer}"),
          show=False)
swept = [int(k) for k in view.sweep["k"] if k != view.settings.k]
if swept:                                 # a sweep of one k has no other to move to
    started = time.perf_counter()
    explorer.view(ExplorerConfig(n_components=n_components, k=min(swept, key=lambda k: abs(k - view.settings.k))))
    nb.log(f"{len(explorer.samples)} samples: a new k answered in {time.perf_counter() - started:.3f} s (sweep cached)")
