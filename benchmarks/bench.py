"""Benchmarks that print a ratio against a baseline run side by side in the same process.

``python benchmarks/bench.py extract [--profile default] [--sessions N]``
    The whole study extraction (decode, both passes, filter) on the profile's twin with every
    core, against two baselines run one new process per frame, as the author's ``extract.sh``
    runs its binary: handoverlib's ``thesis-code`` convention (masked full-frame detection, a
    second detection in the crop), and the thesis author's own C++ extractor, built from
    ``../shared/thesis-code`` in a temporary folder (skipped, with the reason, where its Debian
    packages are missing). The baselines run on a sample of the frames and are reported per
    frame. Peak memory of ours is printed.

``python benchmarks/bench.py frame [--frames N]``
    Per-frame extraction of 1080p JPEG frames (decode included): handoverlib's ROI crop against
    the ``thesis-code`` convention, the author's way (black out everything outside the ROI,
    detect over the whole frame, crop 500x500 around the tag and detect it again there). The two run interleaved, frame by
    frame, so machine noise hits both alike.

``python benchmarks/bench.py scaling [--profile default] [--sessions 4] [--repeats 2]``
    The study extraction (both passes, filter) of the profile's twin as it is (never regenerated)
    on the process pool and on a running Dask cluster (a ``LocalCluster`` of single-threaded
    worker processes reached by its address; its start-up and the workers' imports not timed, the
    pool's start-up timed as every run pays it) at 1 and 2 workers, the two engines alternated
    run by run at each number of workers: a table of frames/s with the ratio Dask / pool (the
    median of ``--repeats`` runs each; every run's seconds printed). Next to it the decode-only
    ceiling (every frame decoded whole by ``cv2.imread`` in 2 warm processes), Dask's per-task
    overhead, and a projection (stated as one) to a study the size of HOH. In this process, side
    by side: the two passes with the first pass's object images kept (each frame decoded once)
    against the second pass decoding its frames again (the old way). Peak memory of the workers
    and of this process.

``python benchmarks/bench.py decode [--profile default] [--frames 50]``
    Milliseconds a frame of each way to get at a frame's pixels, on the twin's frames and on the
    real Kinect frames of ``../shared/thesis-data`` (``captures/rgb``, ``figure-frames``): the
    full ``cv2.imread`` of the ceiling, OpenCV's decode with the flip as a copy (before), the
    checked read the extraction does (libjpeg-turbo called directly, flip as a view), the direct
    decode alone, DCT-scaled decodes (1/2, 1/4) and the luma-only decode, whether each gives the
    extraction's pixels, and the tag detection in the ROI next to them, interleaved frame by frame,
    in a process whose allocator keeps frame-sized buffers, as the extraction's workers do.

``python benchmarks/bench.py fastpath [--profile ci] [--repeats 2]``
    The study extraction (both passes, filter; 2 local processes) of the profile's twin with the
    whole-ROI search on whole decoded frames (the default) against the fast paths
    (``decode="partial"``, ``tag_search="tracked"``, both, and ``decode="partial"`` with
    ``tag_search="coarse"``), run alternately in this invocation with the decode-only ceiling
    (every frame decoded whole by ``cv2.imread`` in 2 warm processes); and each one's accuracy
    against the twin's truth side by side (``synth.evaluate.compare_extractions``): rotation
    error of the samples (median, p90, max), the handover-moment precision and recall, the
    samples and rejections counts, the clustering's k and adjusted Rand against the true
    classes, and the frames whose status or reason differs from the default's.

``python benchmarks/bench.py realframes [--rounds 5]``
    Milliseconds a frame, on the thesis's real 1920x1080 Kinect frames (``captures/rgb`` and
    ``figure-frames`` of ``../shared/thesis-data``, tag found or not), of ``cv2.imread`` (the
    decode-only ceiling), the default chain (whole frame decoded, whole ROI searched) and the fast
    path (``decode="partial"``, ``tag_search="coarse"``; every frame a new scene, so never
    tracked), interleaved frame by frame in one process, with how many frames both chains agree on.

``python benchmarks/bench.py tagless [--profile default] [--repeats 2]``
    The study extraction (both passes, filter; 2 local processes) of the profile's tag-free twin
    without tags (``observation="tagless"``; the twin generated when missing) against the tag
    path on the twin with its tags, alternated run by run: frames/s of each and the ratio.

``python benchmarks/bench.py explorer [--samples 3500] [--repeats 5]``
    The cluster explorer on a study of the thesis's size (the 5 clustered features of 15 objects,
    three styles, Gaussian noise): a new k from the cached sweep against the same view with the
    sweep recomputed (what an uncached explorer does on every move of k), interleaved.

``python benchmarks/bench.py train [--images 64] [--batch 32] [--epochs 3] [--all-layers] [--threads N]``
    Training images/s of the chosen settings (the thesis's trainable layers fc6..head, the
    cached-feature fast path, bfloat16 autocast where ``autocast="auto"`` picks it) against plain
    float32 training through the whole network in the same process, the same fast path and plain
    path under bfloat16, inference images/s (float32 and bfloat16) and the peak memory. Random
    227x227 RG-D images and a randomly initialised full-size AlexNet: speed does not depend on the
    weights. ``--all-layers`` adds float32 and bfloat16 training of every layer (what the thesis
    author's TF code really did).
"""
from __future__ import annotations

import argparse
import importlib
import logging
import resource
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np
import simplejpeg

from handoverlib.engine import keep_frame_buffers
from handoverlib.frames.extract import ExtractionConfig, FrameResult, extract_frame
from handoverlib.frames.geometry import crop_around
from handoverlib.imageio import decode_image
from handoverlib.frames.objects import ObjectLibrary, load_objects, write_object_library
from handoverlib.synth.render import SKIN_BGR, bar_object, encode_jpeg, paste_warped, similarity_homography
from handoverlib.frames.tags import TagDetector, detect_in_roi, detect_masked_full_frame
from handoverlib.workflow.workspace import Workspace

WORKSPACE = Workspace.find(Path(__file__).resolve().parent)

log = logging.getLogger(__name__)


def extract_frame_thesis_way(frame: np.ndarray, objects: ObjectLibrary, detector: TagDetector) -> FrameResult:
    """The baseline: the ``thesis-code`` convention, which does what the author's extractor does
    (masked full-frame scan, the tag detected again in the crop, the author's segmentation)."""
    return extract_frame(frame, objects, detector, ExtractionConfig(convention="thesis-code"))


def benchmark_objects(folder: Path, detector: TagDetector) -> ObjectLibrary:
    """The thesis's reference objects when present, else two synthetic bar objects in ``folder``."""
    real = WORKSPACE.thesis_data / "objects"
    if (real / "objects.db").is_file():
        return load_objects(real)
    write_object_library(folder, {2: bar_object(2), 3: bar_object(3, body=(110, 320))}, detector)
    return load_objects(folder)


def scene_background(rng: np.random.Generator, size: tuple[int, int] = (1920, 1080)) -> np.ndarray:
    """A plain room-like 1080p background: a lit wall over a darker table, blurred shapes and
    sensor noise (sigma ~3 grey levels), like a Kinect frame rather than per-pixel white noise."""
    w, h = size
    y = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
    wall = np.array([150, 160, 170], np.float32) * (1.05 - 0.2 * y)
    table = np.array([60, 80, 110], np.float32)
    image = np.where(y > 0.72, table, wall) * np.ones((1, w, 1), np.float32)
    for _ in range(6):
        cx, cy, r = rng.integers(0, w), rng.integers(0, h), rng.integers(40, 200)
        cv2.circle(image, (int(cx), int(cy)), int(r), tuple(float(v) for v in rng.uniform(40, 200, 3)), cv2.FILLED)
    image = cv2.GaussianBlur(image, (0, 0), 5)
    image += rng.normal(0, 3, image.shape).astype(np.float32)
    return np.clip(image, 0, 255).astype(np.uint8)


def make_frames(objects: ObjectLibrary, n: int, seed: int = 0) -> list[bytes]:
    """``n`` mirrored 1080p JPEG frames (quality 90), each with one object and a skin patch."""
    rng = np.random.default_rng(seed)
    base = scene_background(rng)
    ids, frames = list(objects), []
    for i in range(n):
        obj = objects[ids[i % len(ids)]]
        image = obj.image.copy()
        cx, cy = obj.tag_centre.astype(int)
        image[cy + 40:cy + 64, cx - 12:cx + 12] = SKIN_BGR
        H = similarity_homography(rng.uniform(-np.pi, np.pi), rng.uniform(0.5, 0.6), obj.tag_centre,
                                  (rng.uniform(880, 1040), rng.uniform(540, 740)))
        frames.append(encode_jpeg(cv2.flip(paste_warped(base, image, obj.mask, H), 1), 90))
    return frames


def bench_frame(n_frames: int = 40, repeats: int = 3) -> dict[str, float]:
    """Frames/s of handoverlib's extraction and of the thesis-way baseline, and their ratio."""
    with TagDetector() as detector, tempfile.TemporaryDirectory() as tmp:
        objects = benchmark_objects(Path(tmp), detector)
        frames = make_frames(objects, n_frames)
        paths = {"handoverlib (ROI crop)": extract_frame, "thesis way (masked full frame + crop)": extract_frame_thesis_way}
        detection = {"handoverlib (ROI crop)": lambda f: detect_in_roi(detector, f),
                     "thesis way (masked full frame + crop)": lambda f: _thesis_detection(detector, f)}
        seconds = {name: 0.0 for name in paths}
        detect_seconds = {name: 0.0 for name in paths}
        agree = 0
        for _ in range(repeats):
            for data in frames:
                results = {}
                for name, fn in paths.items():
                    start = time.perf_counter()
                    frame = cv2.flip(decode_image(data), 1)
                    results[name] = fn(frame, objects, detector)
                    seconds[name] += time.perf_counter() - start
                    start = time.perf_counter()
                    detection[name](frame)
                    detect_seconds[name] += time.perf_counter() - start
                agree += len({type(r) for r in results.values()}) == 1
    total = n_frames * repeats
    print(f"per-frame extraction, {n_frames} frames x {repeats}, 1920x1080 JPEG, one process:")
    out = {}
    for label, table in (("whole frame (decode included)", seconds), ("tag detection alone", detect_seconds)):
        rates = {name: total / s for name, s in table.items()}
        ours, base = rates.values()
        print(f" {label}:")
        for name, rate in rates.items():
            print(f"  {name:40s} {rate:7.1f} frames/s")
        print(f"  ratio (handoverlib / thesis way)         {ours / base:7.2f}x")
        out[label] = {"ours_fps": ours, "baseline_fps": base, "ratio": ours / base}
    print(f" same outcome on {agree}/{total} frames")
    return out


def _thesis_detection(detector: TagDetector, frame: np.ndarray) -> list:
    tags = detect_masked_full_frame(detector, frame)
    return [detector.detect(crop_around(frame, t.centre, 500)[0]) for t in tags]


_BASELINE_SCRIPT = """
import sys
sys.path.insert(0, sys.argv[3])
from bench import extract_frame_thesis_way
from handoverlib.imageio import read_image
from handoverlib.frames.objects import load_objects
from handoverlib.frames.tags import TagDetector
objects = load_objects(sys.argv[1])
with TagDetector() as detector:
    result = extract_frame_thesis_way(read_image(sys.argv[2], mirrored=True), objects, detector)
print(type(result).__name__)
"""


def bench_extract(profile: str = "default", sessions: int = 2, baseline_frames: int = 12) -> dict[str, float]:
    """Frames/s of :func:`extract_study` (all cores) against one process per frame the thesis's way."""
    import resource
    import subprocess
    import sys

    from handoverlib.study.extraction import extract_study
    from handoverlib.study import Study
    from handoverlib.workflow.profiles import load_profile, prepare_study

    root = prepare_study(load_profile(profile, WORKSPACE))
    study = Study.open(root)
    with tempfile.TemporaryDirectory() as tmp:
        subset = Path(tmp) / "study"
        (subset / "recordings").mkdir(parents=True)
        for name in ("objects", "study.yaml"):
            (subset / name).symlink_to(root / name)
        for s in study.sessions[:sessions]:
            (subset / "recordings" / s.name).symlink_to(s.folder)
        frames = [f for s in study.sessions[:sessions] for f in s.frames()]
        start = time.perf_counter()
        extract_study(subset, Path(tmp) / "out", progress=False)
        elapsed = time.perf_counter() - start
        ours = len(frames) / elapsed
        hashing = _hashing_seconds(frames)
        ours_peak = max(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss,
                        resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss) / 1024
    sample = frames[:: max(1, len(frames) // baseline_frames)][:baseline_frames]
    start = time.perf_counter()
    for path in sample:
        subprocess.run([sys.executable, "-c", _BASELINE_SCRIPT, str(root / "objects"), str(path),
                        str(Path(__file__).resolve().parent)],
                       check=True, capture_output=True)
    base = len(sample) / (time.perf_counter() - start)
    author = _author_rate(root / "objects", sample)
    print(f"study extraction, {len(frames)} frames of {sessions} sessions of the {profile} twin, 1920x1080 JPEG:")
    print(f"  handoverlib (all cores, two passes, filter)   {ours:7.1f} frames/s   (largest process {ours_peak:.0f} MB)")
    print(f"  thesis-code convention, a process per frame ({len(sample)} frames) {base:7.2f} frames/s")
    print(f"  ratio (handoverlib / a process per frame)      {ours / base:7.1f}x")
    print(f"  content hashing of the frames for the cache keys: {hashing * 1000 / len(frames):.2f} ms a frame "
          f"a pass, {2 * hashing / elapsed:.1%} of the extraction's time (both passes hash)")
    out = {"ours_fps": ours, "baseline_fps": base, "ratio": ours / base, "peak_mb": ours_peak}
    if isinstance(author, str):
        print(f"  the author's extractor: not run ({author})")
    else:
        print(f"  the author's C++ extractor, a process per frame as extract.sh ({len(sample)} frames) {author:7.2f} frames/s")
        print(f"  ratio (handoverlib / the author's extractor)   {ours / author:7.1f}x")
        out.update(author_fps=author, author_ratio=ours / author)
    return out


def _hashing_seconds(frames: list[Path]) -> float:
    """Time to hash every frame's content once (what one pass's cache keys cost), page cache warm."""
    from handoverlib.study.cache import file_digest

    start = time.perf_counter()
    for path in frames:
        file_digest(path)
    return time.perf_counter() - start


def _author_rate(objects_dir: Path, frames: list[Path]) -> float | str:
    """Frames/s of the thesis author's C++ extractor (built from ../shared/thesis-code), one process
    per frame as its extract.sh runs it; the reason instead when it cannot be built here."""
    import sys

    sys.path.insert(0, str(WORKSPACE.root / "tools"))
    import thesis_code_oracle as oracle

    with tempfile.TemporaryDirectory() as tmp:
        try:
            binary = oracle.build_extractor(WORKSPACE.thesis_code, Path(tmp))
        except oracle.OracleUnavailable as exc:
            return str(exc).splitlines()[0]
        run_dir = oracle.prepare_run_folder(objects_dir, Path(tmp) / "run")
        _, _, seconds = oracle.run_extractor(binary, run_dir, [f.resolve() for f in frames])
    return len(frames) / seconds


def _train_rate(images: np.ndarray, labels: np.ndarray, **settings) -> tuple[float, "object"]:
    """Images/s of one :func:`handoverlib.classification.training.train` run (epochs x images / wall time)."""
    from handoverlib.classification import AlexNet, TrainConfig, train

    config = TrainConfig(**settings)
    model = AlexNet(2, seed=0)
    start = time.perf_counter()
    history = train(model, images, labels, None, None, config, progress=False)
    return config.epochs * len(images) / (time.perf_counter() - start), history


def bench_train(n_images: int = 64, batch: int = 32, epochs: int = 3, all_layers: bool = False,
                threads: int | None = None) -> dict[str, float]:
    """Training and inference images/s of AlexNet on this machine, ratios against plain float32."""
    import resource

    import torch

    from handoverlib.classification import AlexNet, predict_proba
    from handoverlib.classification.devices import bfloat16_is_faster, cpu_flags

    if threads:
        torch.set_num_threads(threads)
    rng = np.random.default_rng(0)
    images = rng.integers(0, 256, (n_images, 227, 227, 3), dtype=np.uint8)
    labels = rng.integers(0, 2, n_images)
    common = {"batch_size": batch, "epochs": epochs, "eval_batch_size": batch}
    cpu = torch.device("cpu")
    auto = "bfloat16" if bfloat16_is_faster(cpu, full_network=False) else "off"
    base_name = "plain float32 (conv forward every step)"
    runs = {
        base_name: {"cache_features": False, "autocast": "off"},
        "plain bfloat16": {"cache_features": False, "autocast": "bfloat16"},
        "cached features float32": {"cache_features": True, "autocast": "off"},
        "cached features bfloat16": {"cache_features": True, "autocast": "bfloat16"},
    }
    if all_layers:
        runs["all layers trainable float32"] = {"trainable": "all", "autocast": "off"}
        runs["all layers trainable bfloat16"] = {"trainable": "all", "autocast": "bfloat16"}
    predict_proba(AlexNet(2, seed=0), images[:batch], batch)                 # warm-up of oneDNN
    rates, histories = {}, {}
    for name, settings in runs.items():
        rates[name], histories[name] = _train_rate(images, labels, **common, **settings)
    chosen = f"cached features {'bfloat16' if auto == 'bfloat16' else 'float32'}"
    model = AlexNet(2, seed=0)
    inference = {"off": [], "bfloat16": []}
    for _ in range(2):                                                       # interleaved against load noise
        for mode, times in inference.items():
            start = time.perf_counter()
            predict_proba(model, images, batch, autocast=mode)
            times.append(time.perf_counter() - start)
    inference = {mode: n_images / min(times) for mode, times in inference.items()}
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    base = rates[base_name]
    flags = sorted(f for f in cpu_flags() if "bf16" in f or f.startswith("amx") or f in ("avx512f", "avx512_vnni"))
    print(f"AlexNet training, {n_images} random 227x227 images, batch {batch}, {epochs} epochs, "
          f"{torch.get_num_threads()} threads, oneDNN {torch.backends.mkldnn.is_available()}")
    print(f" cpu flags: {' '.join(flags) or '(none relevant)'}; autocast='auto' picks "
          f"{'bfloat16' if auto == 'bfloat16' else 'float32'} on the fast path")
    for name, rate in rates.items():
        mark = "  <- chosen" if name == chosen else ""
        print(f"  {name:42s} {rate:7.2f} images/s  ratio {rate / base:5.2f}x{mark}")
    plain_epoch = _per_epoch(histories[base_name].epoch_seconds)
    cached = histories["cached features float32"]
    fc_epoch, cache = _per_epoch(cached.epoch_seconds), cached.feature_seconds
    if plain_epoch and fc_epoch:
        print(f"  per epoch: plain {plain_epoch:.1f} s, cached {fc_epoch:.1f} s after a one-off conv pass of "
              f"{cache:.1f} s; the thesis's 20 epochs: {20 * plain_epoch / (cache + 20 * fc_epoch):.1f}x")
    for mode, rate in inference.items():
        print(f"  inference {'float32' if mode == 'off' else 'bfloat16':32s} {rate:7.2f} images/s")
    print(f"  peak memory (maxrss) {peak:.0f} MB")
    return {"train_rates": rates, "chosen": chosen, "ratio": rates[chosen] / base, "inference": inference,
            "peak_mb": peak}


def explorer_samples(n: int, seed: int = 0):
    """``n`` samples of 15 objects in 3 handover styles, the thesis's 5 clustered features."""
    import pandas as pd

    from handoverlib.frames.features import CLUSTERED_FEATURES
    from handoverlib.thesis import TRAINING_OBJECTS

    rng = np.random.default_rng(seed)
    names = list(TRAINING_OBJECTS.values())
    objects = rng.choice(len(names), n)
    centres = rng.normal(0, 1, (3, len(CLUSTERED_FEATURES)))
    X = centres[objects % 3] + rng.normal(0, 0.35, (n, len(CLUSTERED_FEATURES)))
    return pd.DataFrame({"object": np.array(names)[objects], **dict(zip(CLUSTERED_FEATURES, X.T))})


def bench_explorer(n_samples: int = 3500, repeats: int = 5) -> dict[str, float]:
    from handoverlib.clustering.explorer import ClusterExplorer, ExplorerConfig

    samples = explorer_samples(n_samples)
    explorer = ClusterExplorer(samples)
    start = time.perf_counter()
    explorer.view(ExplorerConfig())
    first = time.perf_counter() - start
    cached, cold = [], []
    for i in range(repeats):
        k = 3 + i % 10
        start = time.perf_counter()
        explorer.view(ExplorerConfig(k=k))
        cached.append(time.perf_counter() - start)
        start = time.perf_counter()
        ClusterExplorer(samples).view(ExplorerConfig(k=k))
        cold.append(time.perf_counter() - start)
    out = {"samples": n_samples, "first_view_s": first, "new_k_cached_s": float(np.median(cached)),
           "new_k_recomputed_s": float(np.median(cold))}
    out["ratio"] = out["new_k_recomputed_s"] / out["new_k_cached_s"]
    print(f"explorer, {n_samples} samples: first view {first:.2f} s; a new k {out['new_k_cached_s']:.3f} s from the "
          f"cached sweep against {out['new_k_recomputed_s']:.2f} s recomputed ({out['ratio']:.0f}x)")
    out["app_new_k_s"] = _app_new_k(explorer, repeats)
    print(f"the widgets' whole update for a new k (curves, heat map, scatter, Fig 4.6 on the objects): "
          f"{out['app_new_k_s']:.2f} s")
    return out


def _app_new_k(explorer, repeats: int) -> float:
    """Median time of moving the k slider in :class:`~handoverlib.workflow.explorer_app.ExplorerApp`, every view redrawn."""
    from handoverlib.workflow.explorer_app import ExplorerApp

    folder = WORKSPACE.thesis_data / "objects"
    objects = {o.name: o for o in load_objects(folder).values()} if (folder / "objects.db").is_file() else None
    app = ExplorerApp(explorer, objects=objects)
    seconds = []
    for i in range(repeats):
        start = time.perf_counter()
        app.controls["k"].value = 3 + (i + 1) % 10
        seconds.append(time.perf_counter() - start)
    return float(np.median(seconds))


def _per_epoch(seconds: list[float]) -> float:
    return float(np.median(seconds)) if seconds else 0.0


def _decode_ceiling(frames: list[Path], workers: int) -> float:
    """Frames/s of decoding every frame whole with ``cv2.imread`` in ``workers`` warm processes."""
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawned: a process forked after pandas' or pyarrow's threads ran can inherit a held lock and hang
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        list(pool.map(_decode_all, [frames[:4]] * workers))                    # warm up
        start = time.perf_counter()
        list(pool.map(_decode_all, [frames[i::workers] for i in range(workers)]))
    return len(frames) / (time.perf_counter() - start)


def _decode_all(frames: list[Path]) -> int:
    cv2.setNumThreads(1)
    return sum(cv2.imread(str(f)) is not None for f in frames)


def _dask_task_overhead(workers: int, n: int = 400) -> float:
    """Seconds of scheduling per task on a Dask LocalCluster: ``n`` no-op tasks round trip."""
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            Client(cluster) as client:
        client.gather(client.map(_identity, range(20), pure=False))
        start = time.perf_counter()
        client.gather(client.map(_identity, range(n), pure=False))
        return (time.perf_counter() - start) / n


def _identity(x):
    return x


def _decoders() -> dict:
    """Ways to get at a frame's pixels: name -> (bytes -> image, whether it gives the extraction's pixels)."""
    def buffer(data):
        return np.frombuffer(data, np.uint8)
    return {
        "cv2.imread colour (the ceiling)": lambda d: cv2.imdecode(buffer(d), cv2.IMREAD_COLOR),
        "OpenCV decode + flip copy (before)": lambda d: cv2.flip(cv2.imdecode(buffer(d), cv2.IMREAD_COLOR), 1),
        "checked read + flip view (now)": lambda d: decode_image(d)[:, ::-1],
        "libjpeg-turbo direct (simplejpeg)": lambda d: simplejpeg.decode_jpeg(d, colorspace="BGR")[:, ::-1],
        "DCT-scaled 1/2": lambda d: cv2.imdecode(buffer(d), cv2.IMREAD_REDUCED_COLOR_2),
        "DCT-scaled 1/4": lambda d: cv2.imdecode(buffer(d), cv2.IMREAD_REDUCED_COLOR_4),
        "luma only (JPEG's Y)": lambda d: cv2.imdecode(buffer(d), cv2.IMREAD_GRAYSCALE),
    }


def bench_decode(profile: str = "default", n_frames: int = 50) -> dict:
    """Per-frame milliseconds of the decoders and of the ROI tag detection, twin and real frames."""
    from handoverlib.study import Study
    from handoverlib.workflow.profiles import load_profile, prepare_study

    cv2.setNumThreads(1)
    keep_frame_buffers()                  # as in the extraction's workers: no page faults per frame
    study = Study.open(prepare_study(load_profile(profile, WORKSPACE)))
    twin = [f for s in study.sessions for f in s.frames()][:n_frames]
    real_root = WORKSPACE.thesis_data
    real = sorted((real_root / "captures" / "rgb").glob("*.jpg")) + sorted((real_root / "figure-frames").glob("*_frame.jpg"))
    detector, results = TagDetector(), {}
    for label, frames in (("twin", twin), ("real Kinect", real)):
        if not frames:
            print(f"{label}: no frames (../shared/thesis-data is absent)")
            continue
        data = [f.read_bytes() for f in frames]
        times = {name: [] for name in [*_decoders(), "tag detection in the ROI"]}
        identical = dict.fromkeys(_decoders(), True)
        for d in data:                 # interleaved: machine noise hits every way alike
            reference = cv2.flip(cv2.imdecode(np.frombuffer(d, np.uint8), cv2.IMREAD_COLOR), 1)
            for name, decode in _decoders().items():
                start = time.perf_counter()
                image = decode(d)
                times[name].append(time.perf_counter() - start)
                if name.startswith("cv2.imread"):         # the ceiling does not flip
                    image = cv2.flip(image, 1)
                identical[name] &= image.shape == reference.shape and np.array_equal(image, reference)
            start = time.perf_counter()
            detect_in_roi(detector, reference)
            times["tag detection in the ROI"].append(time.perf_counter() - start)
        ceiling = np.median(times["cv2.imread colour (the ceiling)"])
        print(f"{label} frames ({len(frames)}, {reference.shape[1]}x{reference.shape[0]}), median ms a frame:")
        for name, seconds in times.items():
            same = "" if name not in identical else ("  the extraction's pixels" if identical[name] else "  other pixels")
            print(f"  {name:36s} {np.median(seconds) * 1000:7.2f}   {np.median(seconds) / ceiling:5.2f}x the ceiling{same}")
        results[label] = {name: float(np.median(v)) for name, v in times.items()}
    detector.close()
    return results


def bench_tagless(profile: str = "default", repeats: int = 2, workers: int = 2) -> dict:
    """Frames/s of the study extraction without tags (the tag-free twin, ``observation="tagless"``)
    against the tag path (the twin with its tags), the two alternated run by run."""
    from handoverlib.study import Study
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig
    from handoverlib.workflow.profiles import load_profile, prepare_study, prepare_tagfree_twin

    loaded = load_profile(profile, WORKSPACE)
    prepare_study(loaded)
    twins = {"tag": (Study.open(loaded.twin_dir), StudyExtractionConfig()),
             "tagless": (Study.open(prepare_tagfree_twin(loaded)), StudyExtractionConfig(observation="tagless"))}
    seconds = {way: [] for way in twins}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for way, (study, settings) in twins.items():
                start = time.perf_counter()
                extract_study(study, Path(tmp) / f"{way}-{r}", settings, workers=workers, progress=False)
                seconds[way].append(time.perf_counter() - start)
    frames = len([f for s in twins["tag"][0].sessions for f in s.frames()])
    rates = {way: frames / float(np.median(s)) for way, s in seconds.items()}
    print(f"study extraction of the {profile} twin ({frames} frames), {workers} local processes, median of {repeats} "
          f"runs each, alternated: the tag path (the twin with its tags) {rates['tag']:.1f} frames/s; without tags "
          f"(the tag-free twin) {rates['tagless']:.1f} frames/s = {rates['tagless'] / rates['tag']:.2f}x the tag path")
    return rates


def bench_real_frames(rounds: int = 5) -> dict:
    """Per-frame milliseconds, on the thesis's real 1080p Kinect frames, of the decode-only
    ceiling, the default chain and the fast path, interleaved frame by frame in one process."""
    from handoverlib.frames.extract import analyse_frame
    from handoverlib.frames.objects import load_objects
    from handoverlib.frames.tags import COARSE_DECIMATE
    from handoverlib.frames.tracking import analyse_frame_files

    root = WORKSPACE.thesis_data
    if root is None or not (root / "objects").is_dir():
        raise SystemExit("../shared/thesis-data is absent: no real frames to measure")
    cv2.setNumThreads(1)
    keep_frame_buffers()                  # as in the extraction's workers
    frames = sorted((root / "captures" / "rgb").glob("*.jpg")) + sorted((root / "figure-frames").glob("*_frame.jpg"))
    objects = load_objects(root / "objects")
    ways = ("cv2.imread (the ceiling)", "whole frame, whole ROI (default)", "partial decode, coarse search")
    seconds, results = dict.fromkeys(ways, 0.0), {}
    folders = {}
    for path in frames:
        folders.setdefault(path.parent, []).append(path.name)
    with TagDetector() as detector, TagDetector(quad_decimate=COARSE_DECIMATE) as coarse:
        for _ in range(rounds):           # the ways alternated folder by folder: machine noise hits each alike
            for folder, names in folders.items():
                start = time.perf_counter()
                for name in names:
                    cv2.imread(str(folder / name))
                seconds[ways[0]] += time.perf_counter() - start
                start = time.perf_counter()
                for name in names:        # as the default extraction reads them: decoded whole, flipped as a view
                    data = (folder / name).read_bytes()
                    results[folder / name] = [analyse_frame(decode_image(data)[:, ::-1], objects, detector)]
                seconds[ways[1]] += time.perf_counter() - start
                start = time.perf_counter()        # as the fast extraction reads a folder: in order, tracked
                outcomes = list(analyse_frame_files(folder, names, objects, detector, decode="partial",
                                                    tag_search="coarse", coarse_detector=coarse))
                seconds[ways[2]] += time.perf_counter() - start
                for name, outcome in zip(names, outcomes):
                    results[folder / name].append(outcome.analysis)
    tags = sum(default.pose is not None for default, _ in results.values())
    same = sum(getattr(d.result, "reason", None) == getattr(f.result, "reason", None)
               and (d.pose is None or abs(np.degrees(d.pose.rotation - f.pose.rotation)) < 0.05)
               for d, f in results.values())
    print(f"the thesis's real Kinect frames ({len(frames)}: captures/rgb and figure-frames, 1920x1080), {rounds} "
          f"rounds, one process: a tag located on {tags} of them; the same result (reason, rotation within "
          f"0.05 deg) from both chains on {same}")
    n = rounds * len(frames)
    ceiling = seconds[ways[0]] / n
    for way in ways:
        print(f"  {way:36s} {seconds[way] / n * 1000:7.2f} ms a frame   {ceiling / (seconds[way] / n):5.2f}x the ceiling's frames/s")
    return {way: seconds[way] / n for way in ways}


def _baseline_in_process(subset: Path, tmp: Path) -> tuple[float, float]:
    """Seconds of the extraction in this process with the object images kept, and with the
    second pass decoding its frames again (the previous behaviour), run one after the other."""
    from handoverlib.study import extraction

    seconds = []
    for name, keep in (("kept", True), ("decode-again", False)):
        original = extraction._read_kept_objects
        if not keep:
            extraction._read_kept_objects = lambda *args: {}
        try:
            start = time.perf_counter()
            extraction.extract_study(subset, tmp / f"in-process-{name}", workers=1, progress=False)
            seconds.append(time.perf_counter() - start)
        finally:
            extraction._read_kept_objects = original
    return seconds[0], seconds[1]


def _twin_as_is(profile: str) -> Path:
    """The profile's twin folder as it is (never generated or regenerated here)."""
    from handoverlib.workflow.profiles import load_profile

    root = load_profile(profile, WORKSPACE).twin_dir
    if root is None or not (root / "study.yaml").is_file():
        raise SystemExit(f"no twin for the profile {profile!r} (make it: handover synth --profile {profile})")
    return root


def bench_scaling(profile: str = "default", sessions: int = 4, repeats: int = 2, hoh_seconds: float = 3.0) -> dict:
    """Study extraction frames/s of the process pool and the Dask engine at 1 and 2 workers (the
    ratio Dask / pool), the decode-only ceiling, Dask's per-task overhead, and a projection to a
    HOH-sized study."""
    from distributed import Client, LocalCluster

    from handoverlib.study import Study
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig

    logging.getLogger("distributed").setLevel(logging.WARNING)     # not each worker's start and close
    root = _twin_as_is(profile)
    study = Study.open(root)
    chosen = study.sessions[:sessions]
    frames = [f for s in chosen for f in s.frames()]
    seconds: dict[tuple[str, int], list[float]] = {}
    imports: dict[int, float] = {}
    with tempfile.TemporaryDirectory() as tmp:
        subset = Path(tmp) / "study"
        (subset / "recordings").mkdir(parents=True)
        for name in ("objects", "study.yaml"):
            (subset / name).symlink_to(root / name)
        for s in chosen:
            (subset / "recordings" / s.name).symlink_to(s.folder)
        for workers in (1, 2):
            # a running cluster, as a user's is: its start-up and the workers' imports are not timed
            # (the pool's start-up is: extract_study starts its processes every run)
            with LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                              dashboard_address=None) as cluster:
                start = time.perf_counter()
                with Client(cluster.scheduler_address) as client:
                    client.run(importlib.import_module, "handoverlib.study.extraction")
                imports[workers] = time.perf_counter() - start
                for r in range(repeats):             # alternately: machine noise hits both engines alike
                    for engine, scheduler in (("processes", None), ("dask", cluster.scheduler_address)):
                        out = Path(tmp) / f"out-{engine}-{workers}-{r}"
                        start = time.perf_counter()
                        extract_study(subset, out, StudyExtractionConfig(), workers=workers, progress=False,
                                      scheduler=scheduler)
                        seconds.setdefault((engine, workers), []).append(time.perf_counter() - start)
        workers_peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024
        kept_s, again_s = _baseline_in_process(subset, Path(tmp))
    rates = {key: len(frames) / float(np.median(s)) for key, s in seconds.items()}
    ceiling = _decode_ceiling(frames, 2)
    overhead = _dask_task_overhead(2)
    print(f"study extraction of {len(frames)} frames ({len(chosen)} sessions of the {profile} twin), both passes and "
          f"the filter, median of {repeats} run(s) each, the two engines alternated at each number of workers:")
    print("  workers   process pool (frames/s)   Dask engine (frames/s)   Dask / pool")
    for workers in (1, 2):
        pool, dask = rates[("processes", workers)], rates[("dask", workers)]
        print(f"  {workers:7d}   {pool:23.1f}   {dask:22.1f}   {dask / pool:11.2f}")
    print(f"  2 workers / 1: process pool {rates[('processes', 2)] / rates[('processes', 1)]:.2f}x, "
          f"Dask {rates[('dask', 2)] / rates[('dask', 1)]:.2f}x (the pool with 1 worker is this process)")
    print(f"  not in the table: the fresh cluster's workers importing the package, "
          f"{', '.join(f'{imports[w]:.1f} s ({w} worker(s))' for w in imports)}: what a cluster's first run pays")
    print("  every run, s: " + "; ".join(f"{e} {w}: " + ", ".join(f"{x:.1f}" for x in s)
                                       for (e, w), s in seconds.items()))
    print(f"  decode-only ceiling (cv2.imread, 2 warm processes): {ceiling:.1f} frames/s; "
          f"extraction on 2 processes / ceiling = {rates[('processes', 2)] / ceiling:.2f}")
    print(f"  in this process, 1 worker: each frame decoded once {len(frames) / kept_s:.1f} frames/s, the second pass "
          f"decoding its frames again {len(frames) / again_s:.1f} frames/s: {again_s / kept_s:.2f}x")
    print(f"  peak memory: a worker process {workers_peak:.0f} MiB, this process "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MiB")
    chunk = StudyExtractionConfig().chunk_size
    print(f"  Dask scheduling overhead: {overhead * 1000:.2f} ms a task; a task is a chunk of {chunk} frames, so "
          f"{overhead / (chunk / rates[('dask', 1)]):.2%} of a chunk's work")
    per_worker = rates[("dask", 1)]
    hoh_frames = 2720 * hoh_seconds * 30
    print(f"  projection (not a measurement): a HOH-sized study, 2,720 handovers x {hoh_seconds:g} s x 30 frames/s = "
          f"{hoh_frames:,.0f} frames; at {per_worker:.1f} frames/s a worker and perfect scaling,")
    for nodes, cores in ((1, 2), (1, 32), (10, 32)):
        hours = hoh_frames / (per_worker * nodes * cores) / 3600
        print(f"    {nodes:3d} node(s) x {cores:2d} workers: {hours:7.2f} h")
    return {"rates": {f"{e} {w}": r for (e, w), r in rates.items()},
            "dask_vs_pool": {w: rates[("dask", w)] / rates[("processes", w)] for w in (1, 2)},
            "ceiling": ceiling, "overhead_s": overhead, "kept_vs_decode_again": again_s / kept_s}


FAST_PATHS = {"whole frame, whole ROI (default)": {},
              "partial decode": {"decode": "partial"},
              "tracked search": {"tag_search": "tracked"},
              "partial + tracked": {"decode": "partial", "tag_search": "tracked"},
              "partial + coarse": {"decode": "partial", "tag_search": "coarse"}}


def bench_fastpath(profile: str = "ci", repeats: int = 2, workers: int = 2) -> dict:
    """Extraction frames/s and accuracy against the twin's truth of the default and the fast paths."""
    import pandas as pd

    from handoverlib.classification.classes import true_classes
    from handoverlib.study import Study
    from handoverlib.study.extraction import extract_study
    from handoverlib.study.settings import StudyExtractionConfig
    from handoverlib.synth.evaluate import compare_extractions
    from handoverlib.workflow.profiles import load_profile

    loaded = load_profile(profile, WORKSPACE)
    root = loaded.twin_dir                                    # as it is: never regenerated here
    if root is None or not (root / "truth" / "frames.csv").is_file():
        raise SystemExit(f"no twin with its truth for the profile {profile!r} (make it: handover synth --profile {profile})")
    study = Study.open(root)
    frames = [f for s in study.sessions for f in s.frames()]
    truth = pd.read_csv(root / "truth" / "frames.csv")
    ceilings, seconds, results = [], {name: [] for name in FAST_PATHS}, {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):                 # alternately: machine noise hits every way alike
            ceilings.append(_decode_ceiling(frames, workers))
            for i, (name, options) in enumerate(FAST_PATHS.items()):
                start = time.perf_counter()
                results[name] = extract_study(study, Path(tmp) / f"{r}-{i}", StudyExtractionConfig(**options),
                                              workers=workers, progress=False)
                seconds[name].append(time.perf_counter() - start)
    ceiling = float(np.median(ceilings))
    table = compare_extractions(results, truth, loaded.settings.clustering, true_classes(study)).T
    fps = {name: len(frames) / float(np.median(s)) for name, s in seconds.items()}
    table.loc["frames/s"] = list(fps.values())
    table.loc["/ ceiling"] = [f / ceiling for f in fps.values()]
    chain = _chain_rates(study, repeats)
    default = next(iter(FAST_PATHS))
    table.loc["x the default"] = [f / fps[default] for f in fps.values()]
    table.loc["one process, the chain alone: frames/s"] = [chain[n] for n in FAST_PATHS]
    table.loc["one process: x the default"] = [chain[n] / chain[default] for n in FAST_PATHS]
    command = _command_rates(root, frames, workers, repeats)
    print(f"study extraction of {len(frames)} frames ({len(study.sessions)} sessions of the {profile} twin, "
          f"1920x1080 JPEG), both passes and the filter, {workers} local processes, median of {repeats} runs each, "
          f"alternated with the ceiling:")
    print(f"  decode-only ceiling (cv2.imread of every whole frame, {workers} warm processes): {ceiling:.1f} frames/s "
          f"(runs: {', '.join(f'{c:.1f}' for c in ceilings)})")
    with pd.option_context("display.width", 220, "display.max_colwidth", 30, "display.float_format", "{:.4g}".format):
        print(table.to_string())
    print(f"`handover extract {root} --decode partial --tag-search coarse --workers {workers}`, the command as a user "
          f"runs it (its interpreter's start-up and imports included), {repeats} runs alternated with the ceiling:")
    for (fps, ceiling_fps) in command:
        print(f"  {fps:.1f} frames/s against a ceiling of {ceiling_fps:.1f} frames/s measured just before: "
              f"{fps / ceiling_fps:.3f}")
    return {"ceiling": ceiling, "table": table.to_dict(), "command": command}


def _command_rates(root: Path, frames: list[Path], workers: int, repeats: int) -> list[tuple[float, float]]:
    """``(frames/s of the handover extract command with the fast path, the ceiling's frames/s
    just before it)`` of each of ``repeats`` runs."""
    import subprocess
    import sys

    handover = Path(sys.executable).with_name("handover")
    rates = []
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            ceiling = _decode_ceiling(frames, workers)
            start = time.perf_counter()
            subprocess.run([str(handover), "extract", str(root), "--out", str(Path(tmp) / str(r)), "--decode", "partial",
                            "--tag-search", "coarse", "--workers", str(workers)], check=True, capture_output=True)
            rates.append((len(frames) / (time.perf_counter() - start), ceiling))
    return rates


def _chain_rates(study, repeats: int) -> dict[str, float]:
    """Frames/s of the per-frame chain (read, decode, search, pose, grasp) in this process, each
    way over every session in turn, the ways alternated session by session (no pool start-up,
    no cache, no filter): the default reads each frame whole and searches its ROI."""
    from handoverlib.frames.extract import analyse_frame
    from handoverlib.frames.tracking import analyse_frame_files
    from handoverlib.study.sources import read_frames

    cv2.setNumThreads(1)
    keep_frame_buffers()                  # as in the extraction's workers
    objects, seconds, count = study.objects, dict.fromkeys(FAST_PATHS, 0.0), 0
    with TagDetector() as detector:
        for _ in range(repeats):
            for session in study.sessions:
                folder = session.folder / "rgb"
                names = sorted(p.name for p in folder.glob("*.jpg"))
                count += len(names)
                for name, options in FAST_PATHS.items():
                    start = time.perf_counter()
                    if options:
                        for _ in analyse_frame_files(folder, names, objects, detector, decode=options.get("decode", "full"),
                                                     tag_search=options.get("tag_search", "roi")):
                            pass
                    else:                 # as the extraction's default reads them: decoded whole, flipped as a view
                        for _, frame in read_frames(folder, names, mirrored=True, flip_view=True):
                            analyse_frame(frame, objects, detector)
                    seconds[name] += time.perf_counter() - start
    return {name: count / s for name, s in seconds.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python benchmarks/bench.py", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="which", required=True)
    p = sub.add_parser("frame", help="per-frame extraction vs the thesis's detection path")
    p.add_argument("--frames", type=int, default=40)
    p.add_argument("--repeats", type=int, default=3)
    p = sub.add_parser("extract", help="study extraction vs one process per frame the thesis's way")
    p.add_argument("--profile", default="default")
    p.add_argument("--sessions", type=int, default=2)
    p = sub.add_parser("scaling", help="extraction frames/s of the process pool and the Dask engine at 1 and 2 "
                                       "workers, decode ceiling, projection")
    p.add_argument("--profile", default="default")
    p.add_argument("--sessions", type=int, default=4)
    p.add_argument("--repeats", type=int, default=2)
    p = sub.add_parser("decode", help="ms a frame of the ways to decode it, twin and real frames, and the tag detection")
    p.add_argument("--profile", default="default")
    p.add_argument("--frames", type=int, default=50)
    p = sub.add_parser("fastpath", help="extraction with partial decode / tracked tag search vs the default, "
                                        "frames/s and accuracy against the twin's truth")
    p.add_argument("--profile", default="ci")
    p.add_argument("--repeats", type=int, default=2)
    p = sub.add_parser("realframes", help="the default chain and the fast path vs the decode-only ceiling on the "
                                          "thesis's real Kinect frames")
    p.add_argument("--rounds", type=int, default=5)
    p = sub.add_parser("tagless", help="the study extraction without tags (tag-free twin) vs the tag path, frames/s")
    p.add_argument("--profile", default="default")
    p.add_argument("--repeats", type=int, default=2)
    p = sub.add_parser("explorer", help="cluster explorer: a new k from the cached sweep vs recomputed")
    p.add_argument("--samples", type=int, default=3500)
    p.add_argument("--repeats", type=int, default=5)
    p = sub.add_parser("train", help="AlexNet training: cached-feature fast path and bfloat16 vs plain float32")
    p.add_argument("--images", type=int, default=64)
    p.add_argument("--batch", type=int, default=32)
    p.add_argument("--epochs", type=int, default=3)
    p.add_argument("--all-layers", action="store_true", help="also train every layer (slow)")
    p.add_argument("--threads", type=int, default=None, help="torch intra-op threads (default: torch's)")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.WARNING)
    if args.which == "frame":
        bench_frame(args.frames, args.repeats)
    elif args.which == "explorer":
        bench_explorer(args.samples, args.repeats)
    elif args.which == "train":
        bench_train(args.images, args.batch, args.epochs, args.all_layers, args.threads)
    elif args.which == "decode":
        bench_decode(args.profile, args.frames)
    elif args.which == "fastpath":
        bench_fastpath(args.profile, args.repeats)
    elif args.which == "realframes":
        bench_real_frames(args.rounds)
    elif args.which == "tagless":
        bench_tagless(args.profile, args.repeats)
    elif args.which == "scaling":
        bench_scaling(args.profile, args.sessions, args.repeats)
    else:
        bench_extract(args.profile, args.sessions)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
