"""RGB-D captures: an object lying on a table, photographed top-down by a Kinect v2 (thesis 3.4).

:func:`render_capture` renders one capture under a :class:`~handoverlib.synth.rig.CaptureRigConfig`
(the rig and the ranges it randomises: background, light, camera, sensor noise, depth artefacts,
JPEG quality), by default the thesis's: top-down on white paper on a table.

Output: registered colour 512x424 (BGR) and raw float32 depth 512x424 in millimetres
(0 = no reading), with Kinect v2 artefacts: noise growing with distance, no reading or flying
pixels at object edges, glass nearly invisible in colour (rim, highlights, the background seen
through it) and returning the table behind it or nothing (holes, multipath), specular metal
that drops out, the colour camera's blind band.

With ``rgb=True`` it also renders the full-resolution colour view (1920x1080) of the same scene,
the image a reference object is cut from (issue 36: ``handover objects add``). The object is in
it at its reference image's own scale (1 colour px = 1 reference px, whatever the camera
height), so a 500x500 reference cut from it at its own scale has the twin's reference's px/mm.
The registered image is that view seen by the depth camera: a similarity without rotation,
:func:`rgb_to_registered` (unmirrored colour px -> unmirrored registered px), whose scale is the
capture's registered px per reference px. The twin's reference shots
(:func:`shot_height_mm`) are taken from the height that makes it the real Kinect's: 0.337 with
the colour image's centre at registered (276.5, 197.0), measured on the thesis's Kinect shots.
The colour view is cheap: the reference image warped over the registered scene's background,
shadow and light brought up to full resolution, with the same glass, recolouring and metal, a
fine grain and sensor noise; it has no specular spots and no broken glass rim.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from handoverlib.synth.drawing import RenderedObject
from handoverlib.synth.rig import CaptureRigConfig

WIDTH, HEIGHT = 512, 424
CAPTURE_PX_PER_MM = 0.5          # the real captures: a 250 mm knife spans ~120 px at ~670 mm
REFERENCE_HEIGHT_MM = 670.0      # camera height of that scale
RGB_WIDTH, RGB_HEIGHT = 1920, 1080
#: The real Kinect v2's colour -> registered map on the thesis's shots of objects on a table
#: (unmirrored px): a similarity of scale 0.337 without rotation (median over the 21 of its 27
#: shots where both images show the tag: scale 0.329-0.342, rotation within 1.5 degrees), taking
#: the colour image's centre to registered (276.5, 197.0); the colour image covers registered
#: rows 15-379 (the registered image's blind band below).
KINECT_RGB_TO_REGISTERED_SCALE = 0.337
KINECT_RGB_CENTRE_IN_REGISTERED = (276.5, 197.0)


@dataclass(frozen=True)
class RenderedCapture:
    """The twin's record of one rendered RGB-D capture: the images and where the object truly is.

    The study writes the images to disk (mirrored, like the Kinect), where the classification
    stage reads them back as :class:`handoverlib.rgbd.capture.RGBDCapture`.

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
        The background kind (:data:`~handoverlib.synth.rig.BACKGROUNDS`).
    jpeg_quality : int
        The quality the colour image is to be stored at.
    tagged : bool
        The object carries its tag in this capture.
    rgb : ndarray, shape (1080, 1920, 3), uint8, optional
        The full-resolution colour view of the same scene, BGR, unmirrored (None unless
        :func:`render_capture` was asked for it).
    rgb_homography : ndarray, shape (3, 3), optional
        Reference-image px -> colour-view px: a rotation and a shift, the reference's own scale.
    rgb_to_registered : ndarray, shape (3, 3), optional
        Colour-view px -> capture px (:func:`rgb_to_registered`).
    rgb_inside : bool, optional
        The whole object is inside the colour view.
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
    rgb: np.ndarray | None = field(default=None, repr=False)
    rgb_homography: np.ndarray | None = field(default=None, repr=False)
    rgb_to_registered: np.ndarray | None = field(default=None, repr=False)
    rgb_inside: bool | None = None


def rgb_to_registered(scale: float, centre: tuple[float, float] = KINECT_RGB_CENTRE_IN_REGISTERED) -> np.ndarray:
    """The similarity from the colour view to the registered image, both unmirrored.

    Parameters
    ----------
    scale : float
        Registered px per colour px (the real Kinect's: :data:`KINECT_RGB_TO_REGISTERED_SCALE`).
    centre : (float, float)
        Where the colour image's centre, px (959.5, 539.5), lands in the registered image, px.

    Returns
    -------
    ndarray, shape (3, 3)
        ``[[s, 0, tx], [0, s, ty], [0, 0, 1]]``: no rotation, the cameras side by side. In the
        stored (mirrored) images the same map is ``F_reg @ S @ F_rgb``, with ``F`` the flip
        ``x -> width - 1 - x`` of each image: the colour centre lands at (511 - 276.5, 197.0).
    """
    cx, cy = (RGB_WIDTH - 1) / 2, (RGB_HEIGHT - 1) / 2
    return np.array([[scale, 0.0, centre[0] - scale * cx], [0.0, scale, centre[1] - scale * cy], [0.0, 0.0, 1.0]])


def shot_height_mm(obj: RenderedObject) -> float:
    """The camera height (mm) of a reference shot of ``obj``: the one whose registered scale over
    the reference's is the real Kinect's colour-to-registered scale, so that the colour view at
    the reference's scale is registered as the Kinect registers (710 mm for a modelled object
    at 1.4 px/mm)."""
    return CAPTURE_PX_PER_MM * REFERENCE_HEIGHT_MM / (KINECT_RGB_TO_REGISTERED_SCALE * obj.px_per_mm)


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


def _paper(rig: CaptureRigConfig, rng: np.random.Generator) -> tuple[np.ndarray, tuple[int, int, int, int]]:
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


def _background(rig: CaptureRigConfig, rng: np.random.Generator) -> tuple[str, np.ndarray, tuple[int, int, int, int]]:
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


def _place(obj: RenderedObject, area, scale: float, rng: np.random.Generator, rotation: float | None = None
           ) -> tuple[np.ndarray, tuple, float]:
    """Homography reference px -> capture px putting the object inside ``area`` at a random angle
    (``rotation`` degrees when given; the angle is drawn either way)."""
    drawn = float(rng.uniform(-180, 180))
    rotation = drawn if rotation is None else float(rotation)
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


def render_capture(obj: RenderedObject, rng: np.random.Generator, rig: CaptureRigConfig = CaptureRigConfig(), *,
                   tagged: bool | None = None, rgb: bool = False, rotation: float | None = None) -> RenderedCapture:
    """One top-down capture of ``obj`` lying at a random place and rotation, under ``rig``.

    Parameters
    ----------
    obj : RenderedObject
        The object in reference pose (its silhouette is what the camera sees from above).
    rng : Generator
        Everything random of this capture is drawn from it.
    rig : CaptureRigConfig
        The rig and its randomisation ranges.
    tagged : bool, optional
        Show the tag on the object; default: drawn with ``rig.tag_share`` for a training object,
        never for a test object. A real reference photograph (``obj.untagged`` is None) always
        shows it.
    rotation : float, optional
        The object's in-plane rotation from its reference pose, degrees (default: drawn in
        (-180, 180); the draw is made either way, so the rest of the capture does not change).
    rgb : bool
        Also render the full-resolution colour view (:attr:`RenderedCapture.rgb`), drawn from
        ``rng`` after everything else: the registered image and the depth are those of the
        same ``rng`` without it.
    """
    kind, colour, area = _background(rig, rng)
    height_mm = _uniform(rng, rig.camera_height_mm)
    scale = CAPTURE_PX_PER_MM * REFERENCE_HEIGHT_MM / height_mm / obj.px_per_mm
    H, centre, rotation = _place(obj, area, scale, rng, rotation)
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
    recolour, metal_gain = None, 1.0
    if rng.random() < rig.object_colour:
        warped, recolour = _recoloured(warped, mask & ~glass & ~metal & ~label, rng)

    if metal.any():
        metal_gain = _uniform(rng, rig.metal_reflection)
        warped = np.where(metal[..., None], warped * metal_gain, warped)
    background = colour
    colour, light = _compose_colour(background, warped, alpha, mask, glass, glass_rim, metal, obj, rig, rng, height_mm)
    depth = _depth(obj, mask, glass, glass_rim, metal, area, kind, rig, rng, height_mm)
    if rig.registered:
        # the Kinect maps colour onto depth pixels: where depth has no reading, colour is black
        # (72-94% of the no-reading pixels are black in the thesis's registered captures)
        colour[depth <= 0] = 0
    quality = int(round(_uniform(rng, rig.jpeg_quality)))
    capture = RenderedCapture(colour, depth, centre, rotation, H, mask, kind, quality, tagged)
    if not rgb:
        return capture
    S = rgb_to_registered(scale)
    H_rgb = np.linalg.inv(S) @ H
    view, inside = _rgb_view(seen, H_rgb, S, background, light, recolour, metal_gain, tagged, rng)
    return replace(capture, rgb=view, rgb_homography=H_rgb / H_rgb[2, 2], rgb_to_registered=S, rgb_inside=inside)


@dataclass(frozen=True)
class _Light:
    """What the registered image's light did, for the colour view of the same scene: the shadow
    (0-1, capture px) and its strength, the glass's visibility, the light field (capture px, BGR
    gains) and the sensor noise's std."""

    shadow: np.ndarray
    strength: float
    visible: float
    field: np.ndarray
    noise: float


def _rgb_view(seen: RenderedObject, H_rgb: np.ndarray, S: np.ndarray, background: np.ndarray, light: _Light,
              recolour, metal_gain: float, tagged: bool, rng: np.random.Generator) -> tuple[np.ndarray, bool]:
    """The colour view (BGR uint8, unmirrored) of a capture's scene and whether the whole object is in it.

    ``S`` takes colour px to capture px: the background, the shadow and the light are the
    registered scene's brought up to the colour image (its edge rows and columns carried on
    beyond it); the object is ``seen`` warped by ``H_rgb`` (reference px -> colour px) with the
    capture's glass visibility, recolouring and metal gain, the tag's label kept as printed."""
    size = (RGB_WIDTH, RGB_HEIGHT)

    def up(image: np.ndarray) -> np.ndarray:
        return cv2.warpAffine(image, S[:2], size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_REPLICATE)

    warped = cv2.warpPerspective(seen.image, H_rgb, size, flags=cv2.INTER_LINEAR).astype(np.float32)
    alpha = cv2.warpPerspective(seen.alpha, H_rgb, size, flags=cv2.INTER_LINEAR).astype(np.float32) / 255
    mask = cv2.warpPerspective(seen.mask, H_rgb, size, flags=cv2.INTER_LINEAR) > 127
    glass = mask & (alpha < 0.8)
    label = _label_mask(seen, H_rgb, size) if tagged else np.zeros(mask.shape, bool)
    metal = mask & ~glass & ~label & (warped.max(axis=2) - warped.min(axis=2) < 25) & (warped.mean(axis=2) > 110)
    if recolour is not None:
        warped = _apply_recolour(warped, mask & ~glass & ~metal & ~label, recolour)
    if metal_gain != 1.0:
        warped = np.where(metal[..., None], warped * metal_gain, warped)
    grain = cv2.resize(rng.normal(0, 2.5, (RGB_HEIGHT // 2, RGB_WIDTH // 2)).astype(np.float32), size)
    table = up(background) + grain[..., None]
    table *= (1 - up(light.shadow) * light.strength)[..., None]
    a = alpha[..., None]
    through = cv2.GaussianBlur(table, (0, 0), 3.6)
    out = np.where(glass[..., None], through * (1 - light.visible) + warped * light.visible, table * (1 - a) + warped * a)
    out = out * up(light.field)
    out += rng.normal(0, light.noise, out.shape).astype(np.float32)
    ys, xs = np.nonzero(seen.mask)
    corners = cv2.perspectiveTransform(np.stack([xs, ys], axis=1)[None].astype(np.float64), H_rgb)[0]
    inside = bool(xs.size and (corners >= 0).all() and (corners[:, 0] <= RGB_WIDTH - 1).all()
                  and (corners[:, 1] <= RGB_HEIGHT - 1).all())
    return np.clip(out, 0, 255).astype(np.uint8), inside


def _label_mask(obj: RenderedObject, H: np.ndarray, size: tuple[int, int] = (WIDTH, HEIGHT)) -> np.ndarray:
    """The tag's white label in the capture (kept as printed: never recoloured, never glaring);
    ``size`` (width, height) of the image ``H`` maps into."""
    side = obj.tag_side_px * 10 / 8 + 2                     # the tag and its one-cell white border
    cx, cy = obj.tag_centre_px
    square = np.array([[[cx - side / 2, cy - side / 2], [cx + side / 2, cy - side / 2],
                        [cx + side / 2, cy + side / 2], [cx - side / 2, cy + side / 2]]], np.float64)
    corners = cv2.perspectiveTransform(square, H).reshape(-1, 2)
    label = np.zeros(size[::-1], np.uint8)
    cv2.fillConvexPoly(label, np.round(corners).astype(np.int32), 1)
    return label > 0


def _recoloured(image: np.ndarray, region: np.ndarray, rng: np.random.Generator
                ) -> tuple[np.ndarray, tuple[float, float, float, float] | None]:
    """``image`` (float BGR) with ``region`` given another hue, saturation and brightness, and
    the change drawn (:func:`_apply_recolour`; None, and nothing drawn, for an empty region)."""
    if not region.any():
        return image, None
    change = (float(rng.uniform(0, 180)), float(rng.uniform(0.3, 1.5)), float(rng.uniform(0, 60)),
              float(rng.uniform(0.4, 1.6)))
    return _apply_recolour(image, region, change), change


def _apply_recolour(image: np.ndarray, region: np.ndarray, change: tuple[float, float, float, float]) -> np.ndarray:
    """``image`` (float BGR) with ``region`` recoloured by ``change``: hue shift (OpenCV's 0-180),
    saturation gain and offset, brightness gain."""
    hue, saturation, offset, brightness = change
    hsv = cv2.cvtColor(np.clip(image, 0, 255).astype(np.uint8), cv2.COLOR_BGR2HSV).astype(np.float32)
    hsv[..., 0] = (hsv[..., 0] + hue) % 180
    hsv[..., 1] = np.clip(hsv[..., 1] * saturation + offset, 0, 255)
    hsv[..., 2] = np.clip(hsv[..., 2] * brightness, 0, 255)
    out = cv2.cvtColor(hsv.astype(np.uint8), cv2.COLOR_HSV2BGR).astype(np.float32)
    return np.where(region[..., None], out, image)


def _compose_colour(background, warped, alpha, mask, glass, glass_rim, metal, obj, rig, rng, height_mm
                    ) -> tuple[np.ndarray, _Light]:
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
    noise = _uniform(rng, rig.colour_noise)
    out += rng.normal(0, noise, out.shape).astype(np.float32)
    out = np.clip(out, 0, 255).astype(np.uint8)
    out[HEIGHT - 44:] = 0                                          # the colour camera's blind band
    out[:14, :100] = 0
    return out, _Light(shadow, float(strength), float(visible), light.astype(np.float32), float(noise))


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
