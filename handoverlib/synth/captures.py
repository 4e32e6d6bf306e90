"""RGB-D captures: an object lying on a table, photographed top-down by a Kinect v2 (thesis 3.4).

The thesis photographed its training and test objects top-down on white paper on a table
(its published test images show it: a bright, nearly uniform background, the table's depth in
the blue channel). The twin renders that rig by default and randomises, within physically
plausible ranges, everything that must not decide the class (:class:`CaptureRig`): the
background (white paper with its tone and wrinkles, the author's dark cutting mat of the
published Kinect shots, a bare wooden table), the light (exposure, colour, a sunlit band and a
shadow from the window, a gradient), the camera (height, hence scale, and tilt), sensor noise,
depth artefacts and JPEG quality.

Output: registered colour 512x424 (BGR) and raw float32 depth 512x424 in millimetres
(0 = no reading), with Kinect v2 artefacts: noise growing with distance, no reading or flying
pixels at object edges, glass nearly invisible in colour (rim, highlights, the background seen
through it) and returning the table behind it or nothing (holes, multipath), specular metal
that drops out, the colour camera's blind band.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import cv2
import numpy as np

from handoverlib.synth.drawing import RenderedObject

WIDTH, HEIGHT = 512, 424
CAPTURE_PX_PER_MM = 0.5          # the real captures: a 250 mm knife spans ~120 px at ~670 mm
REFERENCE_HEIGHT_MM = 670.0      # camera height of that scale
BACKGROUNDS = ("paper", "mat", "wood")


@dataclass(frozen=True)
class CaptureRig:
    """The capture rig and the ranges it is randomised in (domain randomisation).

    Each range ``(lo, hi)`` is drawn uniformly per capture; set ``lo == hi`` to fix it. A
    switch set to ``False`` removes that randomisation (the ablations of the classification
    report do this).

    Attributes
    ----------
    backgrounds : tuple of (str, float)
        Background kinds and their probabilities: ``"paper"`` (white paper on a table, the
        thesis's training and test photographs), ``"mat"`` (the author's dark cutting mat with a
        red frame on a wooden floor, his published Kinect shots), ``"wood"`` (a bare table).
    camera_height_mm : (float, float)
        Camera above the table, mm; the scale is 0.5 px/mm at 670 mm.
    tilt_mm_per_px : float
        Largest depth slope of the table across the image (camera tilt), mm per px, in a random
        direction (the thesis's published shots: 0.1-0.4 mm/px, the table's plane fitted).
    paper_tone : (float, float)
        Grey level of the paper under neutral light.
    wrinkles : bool
        Low-frequency shading and creases on the paper.
    exposure : (float, float)
        Gain of the whole colour image.
    light_tint : float
        Largest per-channel colour cast of the light (fraction).
    sun_band : float
        Probability of a sunlit band from the window across the picture.
    shadow_band : float
        Probability of a shadow band.
    colour_noise : (float, float)
        Sensor noise of the colour image, grey levels (std, before the JPEG and the resampling
        of the prepared image, which smooth it). Set, like the glass below, by an image
        statistic of the thesis's 14 prepared test images (never by a score): the median
        absolute deviation of green around its local background (:func:`~handoverlib.
        classification.descriptors.backgrounds`) is 2-3 levels there, mean 2.64; on the twin's
        prepared captures (its 12 test objects and every third training object, 4 captures each)
        2.59 with this range, 1.84 with generator 10's (2.5, 6.0), 2.82 with (4.5, 8.5).
    depth_noise : (float, float)
        Depth noise at 700 mm, mm (std; grows with the square of the distance).
    edge_dropout : (float, float)
        Share of the object's edge pixels without a depth reading, for an object standing 60 mm
        or more out of the table (less in proportion below: a flat tool makes almost no edge).
    flying_pixels : float
        Share of the remaining edge pixels read between the object and the table (same scaling).
    glass_visibility : (float, float)
        Opacity of glass in colour (0: invisible). The glass defaults (visibility, rim, holes,
        rim dropout, rim gaps, no flying pixels) and ``speckle`` are set so that the twin's glass
        matches the thesis's 8 prepared glass test images in image statistics (never in a score;
        ``tools/glass_statistics.py`` measures them): the readings 30 or more levels nearer than
        the table, holes after JPEG (median 110 px on the default twin's glass test captures,
        largest clump 31; real 123 and 34; with flying pixels at the outline 243 and 49), the
        area of the descriptor model's mask (median 1260 px, real 301; with whole outlines and
        flying pixels 2931: the real glass is found in fragments), and the pixels contrasting
        by more than 24 levels in the central 120 px (148 px, real 342; with whole outlines 297:
        the one statistic the broken outline moves away from the real images).
    glass_rim : (float, float)
        Brightness factor of a glass's rim in colour (below 1 a dark outline, above 1 a glint).
    glass_holes : (float, float)
        Share of a glass object's pixels without a depth reading (the rest read the table behind).
    glass_rim_dropout : float
        Share of a glass's rim pixels without a depth reading.
    glass_edge_flies : bool
        Whether a glass's outline has flying pixels (readings between the glass's top and the
        table) like an opaque object's. The thesis's real glass images show no band of readings
        nearer than the table around a glass (only the faint colour outline, which the JPEG's
        chroma subsampling carries into every channel), so the default is False.
    glass_multipath : float
        Share of a glass's readings offset 5-40 mm nearer (multipath through the glass).
    glass_rim_gaps : (float, float)
        Share of a glass's outline left undrawn in colour, in gaps tens of px long (a real glass's
        wall shows only where the light catches it edge-on: its outline is broken). 0: whole.
    specular : float
        Probability of specular highlights on glass and metal (and of metal's depth dropout).
    jpeg_quality : (int, int)
        Quality of the stored colour JPEG.
    far_border : float
        Probability that the table ends inside the picture, the floor beyond it 150-900 mm
        further (what sets the thesis's depth normalisation: the table lands at 120-210 of 255
        in its test images).
    object_colour : float
        Probability that the object's opaque, coloured parts take another hue, saturation and
        brightness (the class is in the shape, not the paint).
    metal_reflection : (float, float)
        Brightness factor of metal parts (steel seen from above mirrors the room: often dark).
    speckle : (float, float)
        Share of isolated no-reading pixels anywhere.
    registered : bool
        Colour registered onto depth, as the Kinect does: black wherever depth has no reading.
    tag_share : float
        Share of the training objects' captures with the tag on the object (the thesis's objects
        carried their tag for the recordings; the new objects never had one).
    """

    backgrounds: tuple[tuple[str, float], ...] = (("paper", 0.7), ("mat", 0.15), ("wood", 0.15))
    camera_height_mm: tuple[float, float] = (600.0, 800.0)
    tilt_mm_per_px: float = 0.45
    paper_tone: tuple[float, float] = (165.0, 235.0)
    wrinkles: bool = True
    exposure: tuple[float, float] = (0.72, 1.05)
    light_tint: float = 0.08
    sun_band: float = 0.5
    shadow_band: float = 0.4
    colour_noise: tuple[float, float] = (4.0, 8.0)
    depth_noise: tuple[float, float] = (0.5, 3.0)
    edge_dropout: tuple[float, float] = (0.1, 0.6)
    flying_pixels: float = 0.3
    glass_visibility: tuple[float, float] = (0.02, 0.12)
    glass_holes: tuple[float, float] = (0.005, 0.05)
    glass_rim_dropout: float = 0.04
    glass_rim_gaps: tuple[float, float] = (0.3, 0.7)
    glass_multipath: float = 0.05
    glass_edge_flies: bool = False
    glass_rim: tuple[float, float] = (0.8, 1.1)
    specular: float = 0.7
    jpeg_quality: tuple[int, int] = (75, 95)
    tag_share: float = 0.5
    far_border: float = 0.9
    object_colour: float = 0.6
    metal_reflection: tuple[float, float] = (0.3, 1.1)
    registered: bool = True
    speckle: tuple[float, float] = (0.0001, 0.001)

    def __post_init__(self):
        kinds = [k for k, _ in self.backgrounds]
        unknown = sorted(set(kinds) - set(BACKGROUNDS))
        if unknown or not kinds:
            raise ValueError(f"capture backgrounds {unknown or kinds}: use {', '.join(BACKGROUNDS)}")
        if any(p < 0 for _, p in self.backgrounds) or sum(p for _, p in self.backgrounds) <= 0:
            raise ValueError("capture background probabilities must be >= 0 and not all 0")
        if not 0.0 <= self.glass_rim_gaps[0] <= self.glass_rim_gaps[1] <= 1.0:
            raise ValueError(f"capture rig glass_rim_gaps {self.glass_rim_gaps}: shares of the rim, from 0 to 1")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "backgrounds" and isinstance(value, tuple) and value[0] > value[1]:
                raise ValueError(f"capture rig {f.name}: range {value} runs backwards")

    @classmethod
    def dark_mat(cls) -> CaptureRig:
        """The twin before it shot like the thesis: the author's dark mat only, fixed light and
        camera, opaque-looking glass (kept to measure what the new rig changes)."""
        return cls(backgrounds=(("mat", 1.0),), camera_height_mm=(670.0, 670.0), tilt_mm_per_px=0.0,
                   wrinkles=False, exposure=(1.0, 1.0), light_tint=0.0, sun_band=0.0, shadow_band=0.0,
                   colour_noise=(3.0, 3.0), depth_noise=(2.0, 2.0), edge_dropout=(0.6, 0.6), flying_pixels=0.0,
                   speckle=(0.004, 0.004),
                   glass_visibility=(0.45, 0.45), glass_holes=(0.85, 0.85), glass_rim=(0.7, 0.7), specular=0.0,
                   glass_rim_dropout=0.15, glass_rim_gaps=(0.0, 0.0), glass_edge_flies=True,
                   jpeg_quality=(95, 95), tag_share=1.0, far_border=0.0,
                   object_colour=0.0, metal_reflection=(1.0, 1.0), registered=False)

    def without(self, *names: str) -> CaptureRig:
        """This rig with the named randomisations fixed at a neutral value (for ablations):
        ``"background"`` (paper only), ``"light"``, ``"camera"``, ``"depth"``, ``"glass"``, ``"colour"`` (the object's), ``"registration"`` (off), ``"jpeg"``.

        ``"glass"`` fixes the glass's look at the twin's before the thesis rig (the dark-mat
        glass: opaque-looking, visibility 0.45, 85% of it without depth, a whole rim with flying
        pixels all round), not only its randomisation; generator 9's faint glass differed from
        today's only in its whole rim and flying pixels (``glass_rim_gaps=(0, 0)``,
        ``glass_edge_flies=True``)."""
        fixed = {"background": dict(backgrounds=(("paper", 1.0),)),
                 "light": dict(exposure=(1.0, 1.0), light_tint=0.0, sun_band=0.0, shadow_band=0.0, wrinkles=False,
                               paper_tone=(215.0, 215.0)),
                 "camera": dict(camera_height_mm=(670.0, 670.0), tilt_mm_per_px=0.0),
                 "depth": dict(depth_noise=(1.0, 1.0), edge_dropout=(0.5, 0.5), flying_pixels=0.0),
                 "glass": dict(glass_visibility=(0.45, 0.45), glass_holes=(0.85, 0.85), glass_rim=(0.7, 0.7),
                               glass_rim_dropout=0.15, glass_rim_gaps=(0.0, 0.0), glass_edge_flies=True,
                               specular=0.0),
                 "colour": dict(object_colour=0.0, metal_reflection=(1.0, 1.0)),
                 "registration": dict(registered=False),
                 "jpeg": dict(jpeg_quality=(95, 95))}
        unknown = sorted(set(names) - set(fixed))
        if unknown:
            raise ValueError(f"unknown randomisations {unknown}: {', '.join(fixed)}")
        return replace(self, **{k: v for n in names for k, v in fixed[n].items()})


@dataclass(frozen=True)
class RenderedCapture:
    """The twin's record of one rendered RGB-D capture: the images and where the object truly is.

    The study writes the images to disk (mirrored, like the Kinect), where the classification
    stage reads them back as :class:`handoverlib.classification.rgbd.RGBDCapture`.

    Attributes
    ----------
    colour : ndarray, shape (424, 512, 3), uint8
        Registered colour, BGR, unmirrored.
    depth : ndarray, shape (424, 512), float32
        Depth in mm, 0 where there is no reading, unmirrored.
    centre : (float, float)
        The object's reference centre in capture px (x, y).
    rotation : float
        In-plane rotation of the object, degrees.
    homography : ndarray, shape (3, 3)
        Reference-image px -> capture px.
    mask : ndarray, shape (424, 512), bool
        The object's true silhouette.
    background : str
        The background kind (:data:`BACKGROUNDS`).
    jpeg_quality : int
        The quality the colour image is to be stored at.
    tagged : bool
        The object carries its tag in this capture.
    """

    colour: np.ndarray = field(repr=False)
    depth: np.ndarray = field(repr=False)
    centre: tuple[float, float]
    rotation: float
    homography: np.ndarray = field(repr=False)
    mask: np.ndarray = field(default=None, repr=False)
    background: str = "paper"
    jpeg_quality: int = 95
    tagged: bool = True


def _uniform(rng: np.random.Generator, bounds) -> float:
    lo, hi = bounds
    return float(lo) if lo == hi else float(rng.uniform(lo, hi))


def _smooth_noise(rng: np.random.Generator, sigma: float) -> np.ndarray:
    """Zero-mean, unit-std low-frequency noise over the capture."""
    small = rng.normal(0, 1, (HEIGHT // 8 + 2, WIDTH // 8 + 2)).astype(np.float32)
    small = cv2.GaussianBlur(small, (0, 0), max(sigma / 8, 0.5))
    noise = cv2.resize(small, (WIDTH, HEIGHT), interpolation=cv2.INTER_CUBIC)
    return (noise - noise.mean()) / (noise.std() + 1e-6)


def _band(rng: np.random.Generator, width: tuple[float, float], softness: float) -> np.ndarray:
    """A straight band across the picture at a random angle: 1 inside, 0 outside, soft edges."""
    angle = rng.uniform(0, np.pi)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    offset = rng.uniform(-150, 150)
    u = (xx - WIDTH / 2) * np.cos(angle) + (yy - HEIGHT / 2) * np.sin(angle) - offset
    half = rng.uniform(*width) / 2
    return np.clip((half - np.abs(u)) / softness + 0.5, 0, 1).astype(np.float32)


def _paper(rig: CaptureRig, rng: np.random.Generator) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    tone = _uniform(rng, rig.paper_tone)
    colour = np.empty((HEIGHT, WIDTH, 3), np.float32)
    colour[:] = tone * (1 + rng.uniform(-0.03, 0.03, 3))
    if rig.wrinkles:
        colour += (_smooth_noise(rng, 60) * rng.uniform(2, 7))[..., None]
        for _ in range(int(rng.integers(0, 4))):                      # creases: a fold's two sides
            p0 = rng.uniform((0, 0), (WIDTH, HEIGHT)).astype(int)
            p1 = rng.uniform((0, 0), (WIDTH, HEIGHT)).astype(int)
            crease = np.zeros((HEIGHT, WIDTH), np.float32)
            cv2.line(crease, tuple(map(int, p0)), tuple(map(int, p1)), 1.0, 2, cv2.LINE_AA)
            crease = cv2.GaussianBlur(crease, (0, 0), 1.5)
            colour -= (crease * rng.uniform(4, 14))[..., None]
    # the paper is a sheet on the table: the table shows beyond its edges
    x0, y0 = int(rng.uniform(0, 60)), int(rng.uniform(0, 40))
    x1, y1 = WIDTH - int(rng.uniform(0, 60)), HEIGHT - int(rng.uniform(40, 90))
    table = _wood(rng)
    outside = np.ones((HEIGHT, WIDTH), bool)
    outside[y0:y1, x0:x1] = False
    colour[outside] = table[outside]
    return colour, (x0, y0, x1, y1)


def _wood(rng: np.random.Generator) -> np.ndarray:
    base = np.array([rng.uniform(60, 110), rng.uniform(100, 150), rng.uniform(140, 190)], np.float32)
    grain = np.sin(np.arange(WIDTH, dtype=np.float32) / rng.uniform(5, 12) + _smooth_noise(rng, 40)[0] * 2)
    colour = np.broadcast_to(base, (HEIGHT, WIDTH, 3)).copy()
    colour += (grain[None, :] * rng.uniform(5, 14))[..., None]
    return colour


def _mat(rng: np.random.Generator) -> tuple[np.ndarray, tuple[int, int, int, int]]:
    """The author's published shots: a dark cutting mat on a red table on a wooden floor."""
    colour = np.empty((HEIGHT, WIDTH, 3), np.float32)
    colour[:] = (70, 120, 170)
    colour += (np.sin(np.arange(WIDTH, dtype=np.float32) / 9.0) * 12)[None, :, None]
    tx0 = int(rng.integers(40, 110))
    cv2.rectangle(colour, (tx0, 15), (WIDTH - 1, 360), (60, 40, 160), cv2.FILLED)
    mat = (tx0 + 25, 40, WIDTH - 15, 340)
    cv2.rectangle(colour, mat[:2], mat[2:], (35, 38, 30), cv2.FILLED)
    cv2.rectangle(colour, (mat[0] + 30, mat[1] + 20), (mat[2] - 10, mat[3] - 15), (75, 60, 45), cv2.FILLED)
    return colour, mat


def _background(rig: CaptureRig, rng: np.random.Generator) -> tuple[str, np.ndarray, tuple[int, int, int, int]]:
    kinds = [k for k, _ in rig.backgrounds]
    p = np.array([w for _, w in rig.backgrounds], np.float64)
    kind = kinds[int(rng.choice(len(kinds), p=p / p.sum()))]
    if kind == "paper":
        colour, area = _paper(rig, rng)
    elif kind == "mat":
        colour, area = _mat(rng)
    else:
        colour, area = _wood(rng), (0, 0, WIDTH, HEIGHT - 40)
    return kind, colour, area


def _place(obj: RenderedObject, area, scale: float, rng: np.random.Generator) -> tuple[np.ndarray, tuple, float]:
    """Homography reference px -> capture px putting the object inside ``area`` at a random angle."""
    rotation = float(rng.uniform(-180, 180))
    ys, xs = np.nonzero(obj.mask)
    ref_centre = np.array(obj.mask.shape[::-1], np.float64) / 2
    reach = (np.hypot(xs - ref_centre[0], ys - ref_centre[1]).max() if xs.size else 1.0) * scale
    # where the thesis put its objects: around the middle, so a 227 px crop holds no blind band
    x0, y0, x1, y1 = max(area[0] + reach + 4, 130), max(area[1] + reach + 4, 120), \
        min(area[2] - reach - 4, WIDTH - 130), min(area[3] - reach - 4, HEIGHT - 164)
    if x0 > x1:
        x0 = x1 = WIDTH / 2
    if y0 > y1:
        y0 = y1 = (HEIGHT - 44) / 2
    centre = (float(rng.uniform(x0, x1)), float(rng.uniform(y0, y1)))
    c, s = np.cos(np.radians(rotation)), np.sin(np.radians(rotation))
    H = np.array([[scale * c, -scale * s, 0], [scale * s, scale * c, 0], [0, 0, 1.0]])
    H[:2, 2] = np.array(centre) - H[:2, :2] @ ref_centre
    return H, centre, rotation


def render_capture(obj: RenderedObject, rng: np.random.Generator, rig: CaptureRig = CaptureRig(), *,
                   tagged: bool | None = None) -> RenderedCapture:
    """One top-down capture of ``obj`` lying at a random place and rotation, under ``rig``.

    Parameters
    ----------
    obj : RenderedObject
        The object in reference pose (its silhouette is what the camera sees from above).
    rng : Generator
        Everything random of this capture is drawn from it.
    rig : CaptureRig
        The rig and its randomisation ranges.
    tagged : bool, optional
        Show the tag on the object; default: drawn with ``rig.tag_share`` for a training object,
        never for a test object. A real reference photograph (``obj.untagged`` is None) always
        shows it.
    """
    kind, colour, area = _background(rig, rng)
    height_mm = _uniform(rng, rig.camera_height_mm)
    scale = CAPTURE_PX_PER_MM * REFERENCE_HEIGHT_MM / height_mm / obj.px_per_mm
    H, centre, rotation = _place(obj, area, scale, rng)
    if tagged is None:
        tagged = bool(obj.spec.training and rng.random() < rig.tag_share)
    tagged = tagged or obj.untagged is None          # a real reference photograph keeps its tag
    seen = obj.as_photographed(tagged)
    image, ref_mask, alpha = seen.image, seen.mask, seen.alpha
    size = (WIDTH, HEIGHT)
    warped = cv2.warpPerspective(image, H, size, flags=cv2.INTER_AREA).astype(np.float32)
    alpha = cv2.warpPerspective(alpha, H, size, flags=cv2.INTER_LINEAR).astype(np.float32) / 255
    mask = cv2.warpPerspective(ref_mask, H, size, flags=cv2.INTER_LINEAR) > 127
    glass = mask & (alpha < 0.8)
    glass_rim = glass & (cv2.morphologyEx(glass.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0)
    glass_rim |= mask & ~glass & (cv2.dilate(glass.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0)
    label = _label_mask(obj, H) if tagged else np.zeros(mask.shape, bool)
    metal = mask & ~glass & ~label & (warped.max(axis=2) - warped.min(axis=2) < 25) & (warped.mean(axis=2) > 110)
    if rng.random() < rig.object_colour:
        warped = _recoloured(warped, mask & ~glass & ~metal & ~label, rng)

    if metal.any():
        warped = np.where(metal[..., None], warped * _uniform(rng, rig.metal_reflection), warped)
    colour = _compose_colour(colour, warped, alpha, mask, glass, glass_rim, metal, obj, rig, rng, height_mm)
    depth = _depth(obj, mask, glass, glass_rim, metal, area, kind, rig, rng, height_mm)
    if rig.registered:
        # the Kinect maps colour onto depth pixels: where depth has no reading, colour is black
        # (72-94% of the no-reading pixels are black in the thesis's registered captures)
        colour[depth <= 0] = 0
    quality = int(round(_uniform(rng, rig.jpeg_quality)))
    return RenderedCapture(colour, depth, centre, rotation, H, mask, kind, quality, tagged)


def _label_mask(obj: RenderedObject, H: np.ndarray) -> np.ndarray:
    """The tag's white label in the capture (kept as printed: never recoloured, never glaring)."""
    side = obj.tag_side_px * 10 / 8 + 2                     # the tag and its one-cell white border
    cx, cy = obj.tag_centre_px
    square = np.array([[[cx - side / 2, cy - side / 2], [cx + side / 2, cy - side / 2],
                        [cx + side / 2, cy + side / 2], [cx - side / 2, cy + side / 2]]], np.float64)
    corners = cv2.perspectiveTransform(square, H).reshape(-1, 2)
    label = np.zeros((HEIGHT, WIDTH), np.uint8)
    cv2.fillConvexPoly(label, np.round(corners).astype(np.int32), 1)
    return label > 0


def _recoloured(image: np.ndarray, region: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """``image`` (float BGR) with ``region`` given another hue, saturation and brightness."""
    if not region.any():
        return image
    hsv = cv2.cvtColor(np.clip(image, 0, 255).astype(np.uint8), cv2.COLOR_BGR2HSV).astype(np.float32)
    hsv[..., 0] = (hsv[..., 0] + rng.uniform(0, 180)) % 180
    hsv[..., 1] = np.clip(hsv[..., 1] * rng.uniform(0.3, 1.5) + rng.uniform(0, 60), 0, 255)
    hsv[..., 2] = np.clip(hsv[..., 2] * rng.uniform(0.4, 1.6), 0, 255)
    out = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2BGR).astype(np.float32)
    return np.where(region[..., None], out, image)


def _compose_colour(background, warped, alpha, mask, glass, glass_rim, metal, obj, rig, rng, height_mm) -> np.ndarray:
    # the object's shadow on the background, offset away from the light
    shift = rng.normal(0, 1, 2) * obj.spec.thickness_mm * 0.08 * REFERENCE_HEIGHT_MM / height_mm
    M = np.array([[1, 0, shift[0]], [0, 1, shift[1]]], np.float32)
    shadow = cv2.warpAffine(mask.astype(np.float32), M, (WIDTH, HEIGHT))
    shadow = cv2.GaussianBlur(shadow, (0, 0), 2 + obj.spec.thickness_mm / 15)
    mostly_glass = glass.sum() > 0.5 * max(mask.sum(), 1)
    strength = 0.06 if mostly_glass else rng.uniform(0.12, 0.3)
    colour = background * (1 - shadow * strength)[..., None]
    # glass: the background seen through it, slightly displaced and tinted, with a darker rim
    a = alpha[..., None]
    visible = _uniform(rng, rig.glass_visibility)
    through = cv2.GaussianBlur(colour, (0, 0), 1.2)
    tinted = through * (1 - visible) + warped * visible
    opaque = colour * (1 - a) + warped * a
    out = np.where(glass[..., None], tinted, opaque)
    out = np.where(_broken(glass_rim, _uniform(rng, rig.glass_rim_gaps), rng)[..., None],
                   out * _uniform(rng, rig.glass_rim), out)
    if rng.random() < rig.specular and (glass.any() or metal.any()):
        out = _highlights(out, glass | metal, rng)
    # light: exposure, colour cast, gradient, sunlit and shadow bands, sensor noise
    gain = _uniform(rng, rig.exposure) * (1 + rng.uniform(-rig.light_tint, rig.light_tint, 3)).astype(np.float32)
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    direction = rng.uniform(0, 2 * np.pi)
    gradient = 1 + 0.12 * rng.random() * ((xx / WIDTH - 0.5) * np.cos(direction) + (yy / HEIGHT - 0.5) * np.sin(direction))
    light = gradient[..., None] * gain
    if rng.random() < rig.sun_band:
        band = _band(rng, (60, 220), rng.uniform(2, 12))
        light = light * (1 + band[..., None] * rng.uniform(0.15, 0.45) * np.array([0.85, 1.0, 1.05], np.float32))
    if rng.random() < rig.shadow_band:
        band = _band(rng, (60, 260), rng.uniform(4, 20))
        light = light * (1 - band[..., None] * rng.uniform(0.1, 0.3))
    out = out * light
    out += rng.normal(0, _uniform(rng, rig.colour_noise), out.shape).astype(np.float32)
    out = np.clip(out, 0, 255).astype(np.uint8)
    out[HEIGHT - 44:] = 0                                          # the colour camera's blind band
    out[:14, :100] = 0
    return out


def _broken(outline: np.ndarray, gaps: float, rng: np.random.Generator) -> np.ndarray:
    """``outline`` without a share ``gaps`` of its pixels, taken where a smooth noise is lowest
    (gaps of tens of px); ``outline`` itself when ``gaps`` is 0 (no random draw)."""
    if gaps <= 0 or not outline.any():
        return outline
    noise = _smooth_noise(rng, 24)
    return outline & (noise > np.quantile(noise[outline], gaps))


def _highlights(colour: np.ndarray, region: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A few bright specular spots and streaks on ``region``."""
    ys, xs = np.nonzero(region)
    spots = np.zeros(region.shape, np.float32)
    for _ in range(int(rng.integers(1, 6))):
        i = int(rng.integers(len(xs)))
        axes = (int(rng.integers(1, 6)), int(rng.integers(1, 3)))
        cv2.ellipse(spots, (int(xs[i]), int(ys[i])), axes, float(rng.uniform(0, 180)), 0, 360, 1.0, cv2.FILLED)
    spots = cv2.GaussianBlur(spots, (0, 0), 0.8) * region
    return colour * (1 - spots[..., None]) + 250 * spots[..., None]


def _depth(obj, mask, glass, glass_rim, metal, area, kind, rig, rng, height_mm) -> np.ndarray:
    yy, xx = np.mgrid[0:HEIGHT, 0:WIDTH].astype(np.float32)
    tilt, direction = rng.uniform(0, rig.tilt_mm_per_px), rng.uniform(0, 2 * np.pi)
    slope = (tilt * np.cos(direction), tilt * np.sin(direction))
    table = height_mm + slope[0] * (xx - WIDTH / 2) + slope[1] * (yy - HEIGHT / 2)
    depth = table.copy()
    x0, y0, x1, y1 = area
    if kind == "mat":
        depth[y0:y1, x0:x1] -= 3                                   # the mat's thickness
        depth[:, : max(x0 - 25, 0)] += 700                         # the floor beyond the table
    if rng.random() < rig.far_border:
        # the table ends inside the field of view: the floor beyond it sets the depth's maximum
        side, width = int(rng.integers(4)), int(rng.uniform(8, 70))
        beyond = [np.s_[:, :width], np.s_[:, WIDTH - width:], np.s_[:width, :], np.s_[HEIGHT - width:, :]][side]
        depth[beyond] += rng.uniform(150, 900)
    thickness = obj.spec.thickness_mm
    profile = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 2.0)
    solid = mask & ~glass
    depth = depth - thickness * profile * solid
    depth += rng.normal(0, 1.0, depth.shape).astype(np.float32) * (depth / 700.0) ** 2 * _uniform(rng, rig.depth_noise)
    edge = cv2.morphologyEx(mask.astype(np.uint8), cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)) > 0
    # readings drop out where depth jumps: a flat tool lying on the table barely makes an edge
    step = min(1.0, thickness / 60.0)
    if not rig.glass_edge_flies:
        # light passes a glass's edge: the table is read there, neither dropped nor mixed
        edge &= cv2.dilate(glass.astype(np.uint8), np.ones((3, 3), np.uint8)) == 0
    dropped = edge & ~glass & (rng.random(depth.shape) < _uniform(rng, rig.edge_dropout) * step)
    flying = edge & ~dropped & (rng.random(depth.shape) < rig.flying_pixels * step)
    depth[flying] += rng.uniform(-thickness, thickness, int(flying.sum())).astype(np.float32)
    depth[dropped] = 0
    if glass.any():
        # light passes: the table behind, with multipath offsets; no reading in clumps where the
        # curved surface faces the camera (along the middle of a glass lying on its side)
        inside = cv2.distanceTransform(glass.astype(np.uint8), cv2.DIST_L2, 3)
        middle = inside / max(float(inside.max()), 1.0)
        clumps = _smooth_noise(rng, 4) + 2.0 * middle + rng.normal(0, 0.5, depth.shape).astype(np.float32)
        share = _uniform(rng, rig.glass_holes)
        limit = np.quantile(clumps[glass], 1 - share) if share < 1 else -np.inf
        depth[glass & (clumps >= limit)] = 0
        wrong = glass & (depth > 0) & (rng.random(depth.shape) < rig.glass_multipath)
        depth[wrong] -= rng.uniform(5, 40, int(wrong.sum())).astype(np.float32)
        depth[glass_rim & (rng.random(depth.shape) < rig.glass_rim_dropout)] = 0
    if metal.any() and rng.random() < rig.specular:
        glare = metal & (_smooth_noise(rng, 4) > rng.uniform(0.8, 1.6))
        depth[glare] = 0
    depth[rng.random(depth.shape) < _uniform(rng, rig.speckle)] = 0
    depth[:, :6] = 0
    return depth.astype(np.float32)
