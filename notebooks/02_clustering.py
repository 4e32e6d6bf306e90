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
# # Clustering handovers into classes (thesis section 4.1)
#
# The samples of the extraction (5 clustered features per handover) are scaled, reduced by PCA and
# clustered by k-means for every k of the profile's range; k is chosen automatically (elbow range by
# the kneedle method, then the highest mean silhouette inside it) and every object goes to the
# cluster most of its samples fall in. Each result stands next to the thesis's published number.
# On the twin the classes are also compared with the truth (adjusted Rand index).

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from IPython.display import display
import json
import pandas as pd
from handoverlib.clustering import figures
from handoverlib.classification.classes import true_classes as study_true_classes
from handoverlib.clustering.comparison import class_agreement
from handoverlib.clustering.settings import cluster_samples
from handoverlib.frames.objects import load_objects
from handoverlib.workflow.notebook import open_section

nb = open_section(profile, "clustering", reports_dir=reports_dir, overrides=overrides)
study = nb.study
samples = nb.extraction().samples
clustered = cluster_samples(samples, nb.settings.clustering)
model, rule = clustered.model, clustered.rule
thesis = nb.thesis("clustering_results", {})
true_classes = study_true_classes(study)           # None for a recorded study
print(f"{len(samples)} samples of {samples['object'].nunique()} objects")
print(json.dumps(model.choice()))
nb.record(chosen_k=model.k_, elbow_range=list(model.choice()["elbow_range"]))

# %% [markdown]
# ## Table 4.1: principal axes (rows: components; columns: the clustered features)

# %%
from handoverlib.clustering.tables import write_clustering_tables

# every table of the section, under the names `handover cluster` writes too
tables = write_clustering_tables(model, samples, clustered.assignment, clustered.heat, nb.output_dir,
                                 nb.settings.convention, true_classes, rule)
axes = tables.principal_axes
nb.record(pca_variance_kept=float(axes["variance_ratio"].sum()))
dominant = axes.drop(columns="variance_ratio").abs().idxmax(axis=1).rename("dominant feature")
display(axes.round(3).join(dominant))
if thesis.get("pca_principal_axes"):
    print("thesis (Table 4.1):")
    display(pd.DataFrame(thesis["pca_principal_axes"], columns=axes.columns[:-1], index=axes.index[:len(thesis["pca_principal_axes"])]).round(3))

# %% [markdown]
# ## Fig 4.1: variance kept by each principal component

# %%
fig = figures.plot_pca_variance(model.variance_ratio_all_, model.pca_.n_components_, thesis.get("pca_variance_kept"))
nb.figure("fig4_1_pca_variance", fig)
fig

# %% [markdown]
# ## Fig 4.2: inertia and mean silhouette against k, the chosen k marked (thesis: elbow 5-8, k = 6)

# %%
sweep = tables.k_sweep
thesis_sil = {int(k): v for k, v in (thesis.get("mean_silhouette_by_k") or {}).items()}
nb.record(mean_silhouette_by_k={int(k): float(v) for k, v in sweep["mean_silhouette"].items()},
          k_of_highest_silhouette=model.k_silhouette_max_)
fig = figures.plot_k_sweep(sweep, model.choice(), thesis_sil)     # the thesis's silhouettes drawn beside ours
nb.figure("fig4_2_k_sweep", fig)     # its numbers: fig4_2_k_sweep.csv, written with the tables

# %% [markdown]
# ## Fig 4.3: per-sample silhouettes for k - 1, k and k + 1

# %%
fig = figures.plot_silhouettes(model.sweep_.silhouettes, model.sweep_.labels, [model.k_ - 1, model.k_, model.k_ + 1])
nb.figure("fig4_3_silhouettes", fig)
fig

# %% [markdown]
# ## Fig 4.4: samples and centroids in the space of the principal components

# %%
fig = figures.plot_clusters(model.transform(samples), model.labels_, model.kmeans_.cluster_centers_)
nb.figure("fig4_4_clusters", fig)
fig

# %% [markdown]
# ## Fig 4.5: samples of each object in each cluster (boxed: the object's cluster; dashed: by plurality)

# %%
heat, assignment = clustered.heat, clustered.assignment
fig = figures.plot_heat_map(heat, assignment)
nb.figure("fig4_5_heat_map", fig)    # its numbers: fig4_5_heat_map.csv, written with the tables
if thesis.get("samples_per_cluster_k6"):
    published = pd.DataFrame(thesis["samples_per_cluster_k6"]).T
    published.columns = range(1, published.shape[1] + 1)
    fig_thesis = figures.plot_heat_map(published, title="Thesis (Fig 4.5, k = 6, clusters 1-6)")
    nb.figure("fig4_5_heat_map_thesis", fig_thesis)
fig

# %% [markdown]
# ## Table 4.2: object -> class (next to the twin's true class; the thesis's assignment is in the comparison at the end)

# %%
table = tables.assignment             # table4_2_assignment.csv: sorted by cluster, with the true class when known
nb.record(object_cluster={o: int(c) for o, c in assignment["cluster"].items()})
classes = table.groupby("cluster").apply(lambda g: ", ".join(g.index), include_groups=False).rename("objects").to_frame()
classes["kind"] = classes.index.map(assignment.drop_duplicates("cluster").set_index("cluster")["cluster_kind"])
display(table)
display(classes)

# %% [markdown]
# ## Other clusterers on the same features, and agreement with the truth (adjusted Rand index of objects' classes)

# %%
if true_classes:
    print(f"k-means classes vs the twin's true classes: adjusted Rand index {class_agreement(assignment, true_classes):.3f}")
display(tables.clusterers.round(3))            # clusterers.csv
display(tables.clusterers_assignment)          # clusterers_assignment.csv

# %% [markdown]
# ## Fig 4.6: the class settings drawn on every object
#
# Each object turned by the mean presented rotation of its class, with the class's mean grasp
# region (area relative to the object, mean aspect and angle) and centre.

# %%
settings_table = tables.cluster_settings     # cluster_settings.csv
objects = {o.name: o for o in load_objects(nb.profile.objects_dir).values()}
fig = figures.plot_settings_on_objects(objects, assignment, settings_table)
nb.figure("fig4_6_settings_on_objects", fig)
display(settings_table.round(3))
fig

# %% [markdown]
# ## Every number of section 4.1 next to the thesis's

# %%
nb.table("clustering_vs_thesis", nb.comparison(), index=False)
