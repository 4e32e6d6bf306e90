"""Rendering an :class:`ObjectSpec` into a reference image, its mask and its alpha.

The reference pose is drawn at ``px_per_mm`` (1.4 px/mm: a 330 mm hammer fills a 500 px
reference, like the thesis's) centred in a black square, the tag on a white label.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from handoverlib.synth.render import tag_marker
from handoverlib.synth.catalogue import ObjectSpec, Part

REFERENCE_PX_PER_MM = 1.4
REFERENCE_SIZE = 500


@dataclass(frozen=True)
class RenderedObject:
    """An object in reference pose (flipped, unmirrored): BGR image, 0/255 mask, 0-255 alpha
    (glass is partly see-through), the px/mm scale, and where mm maps to px."""

    spec: ObjectSpec
    image: np.ndarray
    mask: np.ndarray
    alpha: np.ndarray
    px_per_mm: float
    origin_px: tuple[float, float]       # pixel of the object's (0, 0) mm point
    tag_centre_px: tuple[float, float]   # centre of the tag in the reference image
    tag_side_px: float                   # side of the tag's black square, px
    #: image, mask and alpha without the tag's label (a modelled object photographed untagged);
    #: None for a real reference photograph, whose tag cannot be taken off
    untagged: tuple[np.ndarray, np.ndarray, np.ndarray] | None = field(default=None, repr=False, compare=False)

    def as_photographed(self, tagged: bool) -> RenderedObject:
        """The object as a camera sees it: with its tag's label (``tagged``, or a real reference
        photograph, whose tag cannot be taken off) or without it (image, mask and alpha of
        ``untagged``). What a capture shows and what its truth is measured on.

        The untagged view keeps the tag's place (``tag_centre_px``, ``tag_side_px``) and
        ``untagged``: where a label would be, not that one is there; a hand on it is placed
        with ``avoid_label=False``."""
        if tagged or self.untagged is None:
            return self
        image, mask, alpha = self.untagged
        return replace(self, image=image, mask=mask, alpha=alpha)


def _part_mask(part: Part, to_px, size: int, s: float) -> np.ndarray:
    m = np.zeros((size, size), np.uint8)
    g = part.geometry
    if part.kind == "rect":
        (x0, y0), (x1, y1) = to_px((g[0], g[1])), to_px((g[2], g[3]))
        r = int(round(g[4] * s))
        x0, y0, x1, y1 = (int(round(v)) for v in (x0, y0, x1, y1))
        r = max(0, min(r, (x1 - x0) // 2, (y1 - y0) // 2))
        cv2.rectangle(m, (x0 + r, y0), (x1 - r, y1), 255, cv2.FILLED)
        cv2.rectangle(m, (x0, y0 + r), (x1, y1 - r), 255, cv2.FILLED)
        for cx, cy in ((x0 + r, y0 + r), (x1 - r, y0 + r), (x0 + r, y1 - r), (x1 - r, y1 - r)):
            if r:
                cv2.circle(m, (cx, cy), r, 255, cv2.FILLED, cv2.LINE_AA)
    elif part.kind == "ellipse":
        c = to_px((g[0], g[1]))
        cv2.ellipse(m, (int(round(c[0])), int(round(c[1]))), (int(round(g[2] * s)), int(round(g[3] * s))),
                    0, 0, 360, 255, cv2.FILLED, cv2.LINE_AA)
    elif part.kind == "ring":
        c = to_px((g[0], g[1]))
        cv2.ellipse(m, (int(round(c[0])), int(round(c[1]))), (int(round(g[2] * s)), int(round(g[3] * s))),
                    0, 0, 360, 255, max(1, int(round(g[4] * s))), cv2.LINE_AA)
    elif part.kind == "poly":
        pts = to_px(np.array(g, np.float64).reshape(-1, 2))
        cv2.fillPoly(m, [np.round(pts).astype(np.int32)], 255, cv2.LINE_AA)
    else:
        raise ValueError(f"unknown part kind {part.kind!r}")
    return m


def _shade(part: Part, mask: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The part's colour with a soft cylindrical shading across it and a little texture."""
    size = mask.shape[0]
    ys, xs = np.nonzero(mask)
    colour = np.array(part.colour, np.float32)
    layer = np.zeros((size, size, 3), np.float32)
    if xs.size == 0:
        return layer
    x0, x1 = xs.min(), xs.max() + 1
    u = (np.arange(size, dtype=np.float32) - (x0 + x1) / 2) / max(1.0, (x1 - x0) / 2)
    shade = np.clip(1.0 - 0.28 * u ** 2, 0.6, 1.0)[None, :, None]
    layer[:] = colour * shade
    if part.material == "metal":
        stripe = np.exp(-((u + 0.35) / 0.12) ** 2)[None, :, None]
        layer += 70 * stripe
    layer += rng.normal(0, 4, (size, size, 1)).astype(np.float32)
    return layer


def render_object(spec: ObjectSpec, px_per_mm: float = REFERENCE_PX_PER_MM,
                  size: int = REFERENCE_SIZE, seed: int = 0) -> RenderedObject:
    """Draw ``spec`` in its reference pose: image on black, mask, alpha (glass ~45% opaque)."""
    rng = np.random.default_rng([seed, spec.tag_id])
    x0, y0, x1, y1 = spec.extent_mm
    s = px_per_mm
    origin = (size / 2 - (x0 + x1) / 2 * s, size / 2 - (y0 + y1) / 2 * s)
    to_px = lambda xy: np.asarray(xy, np.float64) * s + np.asarray(origin)  # noqa: E731
    image = np.zeros((size, size, 3), np.float32)
    mask = np.zeros((size, size), np.uint8)
    alpha = np.zeros((size, size), np.float32)
    for part in spec.parts:
        pm = _part_mask(part, to_px, size, s)
        a = pm.astype(np.float32)[..., None] / 255.0
        image = image * (1 - a) + _shade(part, pm, rng) * a
        opacity = 0.45 if part.material == "glass" else 1.0
        if part.material == "glass":
            edge = cv2.morphologyEx(pm, cv2.MORPH_GRADIENT, np.ones((3, 3), np.uint8)).astype(np.float32) / 255
            image += 60 * edge[..., None]
            opacity = np.maximum(0.45, 0.9 * edge)
        alpha = alpha * (1 - a[..., 0]) + 255 * opacity * a[..., 0]
        mask = np.maximum(mask, pm)
    untagged = _finished(image, mask, alpha)
    # the tag on its white label (opaque, part of the object)
    tag_px = max(24, int(round(spec.tag_mm * s / 8)) * 8)
    cell = tag_px // 8
    label = tag_px + 2 * cell
    cx, cy = to_px(spec.tag_at)
    lx, ly = int(round(cx - label / 2)), int(round(cy - label / 2))
    image[ly:ly + label, lx:lx + label] = 245
    tx, ty = lx + cell, ly + cell
    image[ty:ty + tag_px, tx:tx + tag_px] = tag_marker(spec.tag_id, tag_px)[..., None].astype(np.float32) * 0.92 + 10
    mask[ly:ly + label, lx:lx + label] = 255
    alpha[ly:ly + label, lx:lx + label] = 255
    image, mask, alpha = _finished(image, mask, alpha)
    return RenderedObject(spec, image, mask, alpha, s, origin,
                          (tx + tag_px / 2 - 0.5, ty + tag_px / 2 - 0.5), float(tag_px), untagged)


def _finished(image: np.ndarray, mask: np.ndarray, alpha: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """uint8 image, 0/255 mask and uint8 alpha, black and transparent outside the mask."""
    mask = np.where(mask > 127, 255, 0).astype(np.uint8)
    image = np.clip(image, 0, 255).astype(np.uint8)
    image[mask == 0] = 0
    alpha = np.clip(alpha, 0, 255).astype(np.uint8)
    alpha[mask == 0] = 0
    return image, mask, alpha


def from_reference(spec: ObjectSpec, image: np.ndarray, mask: np.ndarray, tag_corners: np.ndarray) -> RenderedObject:
    """A real reference object (flipped image and mask) in place of the modelled one.

    Its px/mm scale is taken from its tag, assumed ``spec.tag_mm`` wide.
    """
    side = float(np.mean(np.linalg.norm(np.roll(tag_corners, 1, axis=0) - tag_corners, axis=1)))
    centre = tag_corners.mean(axis=0)
    s = side / spec.tag_mm
    origin = (centre[0] - spec.tag_at[0] * s, centre[1] - spec.tag_at[1] * s)
    return RenderedObject(spec, image, mask, mask.copy(), s, origin, (float(centre[0]), float(centre[1])), side)
