# ---
# jupyter:
#   handover:
#     reads:
#     - classification
#     - clustering
#     - convention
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
# # Predicting the handover class of new objects (thesis section 4.2)
#
# Every RG-D photograph of a training object becomes augmented 227x227 images (colour with its blue
# channel replaced by depth) labelled with the class the clustering gave the object; the profile's
# learner (`classification.learner`: the thesis's AlexNet, a compact CNN, or a kernel model on the
# object's shape descriptors) is trained on them and tested on the objects that were never handed
# over. Folds are split by source photograph, so no copy of a validation photograph is trained on;
# the thesis's split (copies shared across folds) is run too, to show what it did to the validation
# accuracy. Every number stands next to the thesis's. The final model, trained on every image, is
# written with its classes' handover settings (`model.pt`, `settings.json`) for notebook 07 and
# `handover settings`.

# %% tags=["parameters"]
profile = "default"    # a profile of params/ (or a YAML file); the runner and papermill inject it
reports_dir = None     # None: the repository's reports/; outputs go to <reports_dir>/<profile>/<section>/
overrides = {}         # values over the profile's, e.g. {"classification": {"epochs": 1}}

# %%
from IPython.display import display
import time
import pandas as pd
from handoverlib.classification import figures
from handoverlib.classification import metrics
from handoverlib.classification.experiments import cross_validate, leave_one_object_out
from handoverlib.frames.tags import TagDetector
from handoverlib.workflow.notebook import open_section
from handoverlib.workflow.pipeline import MODEL_FILE, prepare_classification, train_final_model

nb = open_section(profile, "classification", reports_dir=reports_dir, overrides=overrides)
study = nb.study
prepared = prepare_classification(study, nb.profile)
config, classes, data, inputs = prepared.config, prepared.classes, prepared.data, prepared.inputs
timings = {"images and conv features": prepared.seconds}
print(prepared.summary())

# %% [markdown]
# ## Fig 3.9: colour, depth and the RG-D image the network sees

# %%
from handoverlib.rgbd.locate import locate_in_capture
from handoverlib.rgbd.capture import read_capture
from handoverlib.rgbd.prepare import rgbd_panels
rows = []
with TagDetector() as detector:
    for split in ("train", "test"):
        captures = study.captures(split)
        for name in list(captures)[:2]:
            capture = read_capture(*captures[name][0])
            # a training object is found by its tag (its reference's mask), a new one by depth
            references = {t: o for t, o in study.objects.items() if o.name == name} if split == "train" else {}
            rows.append((name, *rgbd_panels(capture, locate_in_capture(capture, references, detector).centre)))
fig = figures.plot_rgbd_panels(rows)
nb.figure("fig3_9_rgbd", fig)
fig

# %% [markdown]
# ## Table 4.3: the objects never handed over and their labels

# %%
table = (data.test.table.groupby(["object", "class"]).size().rename("images").reset_index()
         .merge(data.test.table.groupby("object")["photo"].nunique().rename("photographs"), on="object"))
nb.table("table4_3_test_objects", table, index=False)
table

# %% [markdown]
# ## Training images per class and object (balanced)

# %%
balance = data.train.table.groupby(["class", "object"]).size().rename("images").reset_index()
balance.to_csv(nb.path("training_images.csv"), index=False)
balance.pivot_table(index="object", columns="class", values="images", fill_value=0)

# %% [markdown]
# ## Table 4.4: validation and test accuracy over the folds (leakage-free folds, and the thesis's split)

# %%
started = time.perf_counter()
cv = cross_validate(data, config, leakage_free=True, inputs=inputs)
timings["cross-validation, leakage-free"] = time.perf_counter() - started
started = time.perf_counter()
cv_thesis = cross_validate(data, config, leakage_free=False, inputs=inputs)
timings["cross-validation, thesis split"] = time.perf_counter() - started
t44 = cv.table_4_4()
rows = {("ours, leakage-free", s): t44.loc[s] for s in t44.index}
rows.update({("ours, thesis split", s): cv_thesis.table_4_4().loc[s] for s in t44.index})
table44 = pd.DataFrame(rows).T.rename_axis(["run", "set"])
nb.table("table4_4_accuracy", table44)
nb.record(table_4_4=t44.to_dict(orient="index"), table_4_4_thesis_split=cv_thesis.table_4_4().to_dict(orient="index"))
print(f"test accuracy on the never-seen objects, mean over folds: {t44.loc['test', 'mean']:.3f}")
print(f"validation accuracy: leakage-free {t44.loc['validation', 'mean']:.3f}, "
      f"thesis split {cv_thesis.table_4_4().loc['validation', 'mean']:.3f}")
table44.round(3)

# %% [markdown]
# ## The learners side by side (same leakage-free folds, same images)
#
# The profile's learner (`classification.learner`) is chosen by the validation accuracy on the
# twin's folds. Beside it: the compact CNN trained whole, the thesis's AlexNet from scratch (its fc
# layers on frozen random conv features), a linear probe on those frozen features, and the kernel
# model on the object's shape descriptors. The real thesis test images are scored, never trained
# on and never used to choose anything.

# %%
from handoverlib.classification.classes import glass_objects
from handoverlib.classification.methods import RealImages, compare_methods
from handoverlib.rgbd.prepare import read_prepared_folder
real_dir = nb.workspace.thesis_data / "test-images-sample"
real = None
if (real_dir / "labels.csv").is_file():
    real_table, real_images = read_prepared_folder(real_dir)
    keep = real_table["class"].isin(data.classes).to_numpy()
    real = RealImages(real_images[keep], real_table["class"].to_numpy()[keep])
started = time.perf_counter()
methods = compare_methods(data, config, real=real, glass=tuple(glass_objects(study)), methods=tuple(config.methods))
timings["methods side by side"] = time.perf_counter() - started
nb.table("methods", methods)
nb.record(methods=methods.drop(columns="description").to_dict(orient="index"), learner=config.learner)
print(f"profile's learner: {config.learner}; best validation accuracy: {methods['validation'].idxmax()}")
methods.drop(columns="description").round(3)

# %% [markdown]
# ## Fig 4.7: loss and accuracy per epoch, every fold

# %%
curves = cv.curves()
fig = figures.plot_training_curves(curves)
nb.figure("fig4_7_curves", fig, data=curves, index=False)
fig

# %% [markdown]
# ## Table 4.5: test accuracy per object over the folds

# %%
t45 = cv.table_4_5()
nb.table("table4_5_per_object", t45)
nb.record(table_4_5=t45.to_dict(orient="index"))
t45.round(3)

# %% [markdown]
# ## Fig 4.8 and Table 4.6: confusion matrix, precision, recall and F1 of the best fold (best on the test objects, as the thesis chose it: optimistic)

# %%
best = cv.best_fold()
confusion = cv.confusion(best)
t46 = cv.table_4_6(best)
nb.table("table4_6_precision_recall", t46)
nb.record(best_fold=int(best.fold), table_4_6={
    **t46[["precision", "recall", "f1"]].to_dict(orient="index"), "validation_accuracy": float(best.val_accuracy),
    "test_accuracy": float(metrics.accuracy(data.labels(data.test.table), best.test_pred))})
fig = figures.plot_confusion(confusion, f"Test images, best fold ({best.fold})")
nb.figure("fig4_8_confusion", fig, data=confusion)
display(t46.round(3))
fig

# %% [markdown]
# ## Fig 4.9 and Appendix A: mispredicted test images of the best fold

# %%
wrong = cv.mispredicted(best)
wrong.to_csv(nb.path("appendix_a_mispredicted.csv"), index=False)
shown = wrong.head(36)
fig = figures.plot_image_grid([data.test.images[r] for r in shown["row"]],
                              [f"{o}: {t} -> {p} ({pr:.2f})" for o, t, p, pr in
                               shown[["object", "true", "predicted", "probability"]].itertuples(index=False)])
nb.figure("fig4_9_mispredicted", fig)
print(f"{len(wrong)} of {len(data.test.table)} test images mispredicted by fold {best.fold}")
fig

# %% [markdown]
# ## Leave one training object out: accuracy on each training object when it was never trained on

# %%
if config.leave_one_object_out:
    started = time.perf_counter()
    loo = leave_one_object_out(data, config, inputs=inputs)
    timings["leave one object out"] = time.perf_counter() - started
    nb.table("leave_one_object_out", loo)
    print(f"mean over objects: {loo['accuracy'].mean():.3f}")
    display(loo.round(3))

# %% [markdown]
# ## The final model (every training image) and the real thesis test images (sim-to-real)

# %%
from handoverlib.classification.final import evaluate_prepared
started = time.perf_counter()
final = train_final_model(study, nb.profile, nb.path(MODEL_FILE), prepared=prepared)
timings["final model"] = time.perf_counter() - started
print(f"model written to {final.model_path}, its handover settings to {final.settings_path}")
if real is not None:
    sim_to_real = evaluate_prepared(final.saved.model, data.classes, real_table, real_images)
    nb.table("real_test_images", sim_to_real, index=False)
    balanced = metrics.balanced_accuracy(sim_to_real["class"], sim_to_real["predicted"])
    nb.record(real_test_images_accuracy=float(sim_to_real["correct"].mean()), real_test_images=len(sim_to_real),
              real_test_images_balanced_accuracy=balanced)
    print(f"the {len(sim_to_real)} real thesis test images: accuracy {sim_to_real['correct'].mean():.3f}, "
          f"balanced accuracy {balanced:.3f} (chance 0.5)")
    display(sim_to_real)

# %% [markdown]
# ## Sim-to-real: every real test image with the final model's prediction, and the confusion matrix
#
# These are the thesis's own hard cases (its appendix A: images its network got wrong), mostly
# glass. Green title: right; red: wrong.

# %%
if real is not None:
    real_confusion = metrics.confusion_matrix(sim_to_real["class"], sim_to_real["predicted"], data.classes)
    fig = figures.plot_predictions(list(real.images), sim_to_real)
    nb.figure("real_test_images_pictures", fig)
    display(fig)
    fig = figures.plot_confusion(real_confusion, f"Real thesis test images (balanced accuracy {balanced:.2f})")
    nb.figure("real_test_images_confusion", fig, data=real_confusion)
    fig

# %% [markdown]
# ## Run time of each stage

# %%
times = pd.Series(timings, name="seconds").round(1)
times["total"] = times.sum()
times.to_frame().to_csv(nb.path("timings.csv"))
times.to_frame()

# %% [markdown]
# ## Every number of section 4.2 next to the thesis's

# %%
nb.table("classification_vs_thesis", nb.comparison(), index=False)
