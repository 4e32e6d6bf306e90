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
# # Clustering handovers into classes (thesis section 4.1)
#
# The samples of the extraction (5 clustered features per handover) are scaled, reduced by PCA and
# clustered by k-means for every k of the profile's range; k is chosen automatically (elbow range by
# the kneedle method, then the highest mean silhouette inside it) and every object goes to the
# cluster most of its samples fall in. Each result stands next to the thesis's published number.
# On the twin the classes are also compared with the truth (adjusted Rand index).

# %% tags=["parameters"]
profile = "default"
output_dir = "reports/default/02_clustering"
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
import json
import pandas as pd
from handoverlib import figures
from handoverlib.cluster import class_agreement, cluster_settings, compare_clusterers
from handoverlib.objects import load_objects
from handoverlib.params import resolve_objects_dir
from handoverlib.pipeline import cluster_samples, study_samples, true_classes
from handoverlib.study import Study
from handoverlib.thesis import reference_results

out = Path(output_dir); out.mkdir(parents=True, exist_ok=True)
study = Study.open(study_dir)
samples = study_samples(study, profile, convention)
clustered = cluster_samples(samples, {"clustering": clustering})
model, rule = clustered.model, clustered.rule
thesis = (reference_results() or {}).get("clustering_results", {})
true_classes = true_classes(study)
print(f"{len(samples)} samples of {samples['object'].nunique()} objects")
print(json.dumps(model.choice()))
(out / "choice.json").write_text(json.dumps(model.choice(), indent=2))

# %% [markdown]
# ## Table 4.1: principal axes (rows: components; columns: the clustered features)

# %%
axes = model.principal_axes()
axes.to_csv(out / "table4_1_principal_axes.csv")
dominant = axes.drop(columns="variance_ratio").abs().idxmax(axis=1).rename("dominant feature")
display(axes.round(3).join(dominant))
if thesis.get("pca_principal_axes"):
    print("thesis (Table 4.1):")
    display(pd.DataFrame(thesis["pca_principal_axes"], columns=axes.columns[:-1], index=axes.index[:len(thesis["pca_principal_axes"])]).round(3))

# %% [markdown]
# ## Fig 4.1: variance kept by each principal component

# %%
fig = figures.plot_pca_variance(model.variance_ratio_all_, model.pca_.n_components_, thesis.get("pca_variance_kept"))
figures.save_figure(fig, out, "fig4_1_pca_variance")
fig

# %% [markdown]
# ## Fig 4.2: inertia and mean silhouette against k, the chosen k marked (thesis: elbow 5-8, k = 6)

# %%
sweep = model.sweep_.table().set_index("k")
thesis_sil = {int(k): v for k, v in (thesis.get("mean_silhouette_by_k") or {}).items()}
sweep.join(pd.Series(thesis_sil, name="thesis_mean_silhouette")).to_csv(out / "fig4_2_k_sweep.csv")
fig = figures.plot_k_sweep(sweep, model.choice(), thesis_sil)
figures.save_figure(fig, out, "fig4_2_k_sweep")
choice = pd.DataFrame({"ours": {"k": model.k_, "elbow range": str(model.choice()["elbow_range"]),
                                "k of highest silhouette overall": model.k_silhouette_max_},
                       "thesis": {"k": thesis.get("chosen_k"), "elbow range": str(thesis.get("elbow_range")),
                                  "k of highest silhouette overall": max(thesis_sil, key=thesis_sil.get) if thesis_sil else None}})
choice.to_csv(out / "k_choice.csv")
display(choice)
fig

# %% [markdown]
# ## Fig 4.3: per-sample silhouettes for k - 1, k and k + 1

# %%
fig = figures.plot_silhouettes(model.sweep_.silhouettes, model.sweep_.labels, [model.k_ - 1, model.k_, model.k_ + 1])
figures.save_figure(fig, out, "fig4_3_silhouettes")
fig

# %% [markdown]
# ## Fig 4.4: samples and centroids in the space of the principal components

# %%
fig = figures.plot_clusters(model.transform(samples), model.labels_, model.kmeans_.cluster_centers_)
figures.save_figure(fig, out, "fig4_4_clusters")
fig

# %% [markdown]
# ## Fig 4.5: samples of each object in each cluster (boxed: the object's cluster; dashed: by plurality)

# %%
heat, assignment = clustered.heat, clustered.assignment
heat.to_csv(out / "fig4_5_heat_map.csv")
fig = figures.plot_heat_map(heat, assignment)
figures.save_figure(fig, out, "fig4_5_heat_map")
if thesis.get("samples_per_cluster_k6"):
    published = pd.DataFrame(thesis["samples_per_cluster_k6"]).T
    published.columns = range(1, published.shape[1] + 1)
    fig_thesis = figures.plot_heat_map(published, title="Thesis (Fig 4.5, k = 6, clusters 1-6)")
    figures.save_figure(fig_thesis, out, "fig4_5_heat_map_thesis")
fig

# %% [markdown]
# ## Table 4.2: object -> class, next to the thesis's assignment

# %%
table = assignment.copy()
thesis_cluster = {obj: name for name, objs in (thesis.get("cluster_assignment") or {}).items() for obj in objs}
table["thesis_cluster"] = [thesis_cluster.get(o, "") for o in table.index]
if true_classes:
    table["true_class"] = [true_classes.get(o, "") for o in table.index]
table = table.sort_values(["cluster", "share"], ascending=[True, False])
table.to_csv(out / "table4_2_assignment.csv")
classes = table.groupby("cluster").apply(lambda g: ", ".join(g.index), include_groups=False).rename("objects").to_frame()
classes["kind"] = classes.index.map(assignment.drop_duplicates("cluster").set_index("cluster")["cluster_kind"])
display(table)
display(classes)

# %% [markdown]
# ## Other clusterers on the same features, and agreement with the truth (adjusted Rand index of objects' classes)

# %%
comparison = compare_clusterers(model, samples, true_classes, rule)
comparison.summary.to_csv(out / "clusterers.csv")
comparison.assignments.to_csv(out / "clusterers_assignment.csv")
if true_classes:
    print(f"k-means classes vs the twin's true classes: adjusted Rand index {class_agreement(assignment, true_classes):.3f}")
display(comparison.summary.round(3))
display(comparison.assignments)

# %% [markdown]
# ## Fig 4.6: the class settings drawn on every object
#
# Each object turned by the mean presented rotation of its class, with the class's mean grasp
# region (area relative to the object, mean aspect and angle) and centre.

# %%
settings_table = cluster_settings(samples, model.labels_, convention)
settings_table.to_csv(out / "cluster_settings.csv")
library = study.objects if objects_dir is None else load_objects(resolve_objects_dir({"objects_dir": objects_dir}, profile))
objects = {o.name: o for o in library.values()}
fig = figures.plot_settings_on_objects(objects, assignment, settings_table)
figures.save_figure(fig, out, "fig4_6_settings_on_objects")
display(settings_table.round(3))
fig
