"""Rendering Kinect-like frames of a handover: room, people, arms, hands and the object.

Frames are drawn unmirrored (giver on the left, receiver on the right) and mirrored only when
written. The object is pasted by a homography from its reference pose; the grasping hand is
drawn over it, so it occludes the object where it holds it.
"""
from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from handoverlib.synth.render import paste_warped, similarity_homography
from handoverlib.synth.behaviour import Participant, TrueGrasp
from handoverlib.synth.drawing import RenderedObject

#: The widest band a hand covers on an object, mm: fractions of a large object (the hammer's
#: head, the cutters) would otherwise give a hand wider than a palm.
HAND_SPAN_MM = 100.0

PHASES = ("fetching", "approach", "moment", "exchange", "after")


@dataclass(frozen=True)
class SessionScene:
    """What stays the same through a session: the lit room with both people in it."""

    background: np.ndarray
    giver_shoulder: tuple[int, int]
    receiver_shoulder: tuple[int, int]
    gain: float


def ycrcb_patch(ycrcb: tuple[int, int, int], shape: tuple[int, int], rng: np.random.Generator) -> np.ndarray:
    """A BGR skin texture of ``shape`` (h, w): the tone with a soft light gradient and grain."""
    h, w = shape
    y, cr, cb = ycrcb
    grad = np.linspace(-10, 8, h, dtype=np.float32)[:, None] + rng.normal(0, 2.5, (h, w)).astype(np.float32)
    patch = np.empty((h, w, 3), np.float32)
    patch[..., 0] = np.clip(y + grad, 0, 255)
    patch[..., 1] = cr + rng.normal(0, 1.2, (h, w))
    patch[..., 2] = cb + rng.normal(0, 1.2, (h, w))
    return cv2.cvtColor(np.clip(patch, 0, 255).astype(np.uint8), cv2.COLOR_YCrCb2BGR)


def session_scene(giver: Participant, receiver: Participant, size: tuple[int, int],
                  rng: np.random.Generator) -> SessionScene:
    """The room (wall, table, a poster, a lamp), lighting for the session and the two people."""
    w, h = size
    gain = float(rng.uniform(0.85, 1.15))
    tint = rng.uniform(0.94, 1.06, 3).astype(np.float32)
    yy = np.linspace(0, 1, h, dtype=np.float32)[:, None, None]
    wall = np.array([175, 180, 178], np.float32) * (1.08 - 0.25 * yy)
    table = np.array([95, 100, 105], np.float32) * (0.9 + 0.2 * yy)
    img = np.where(yy > 0.78, table, wall) * np.ones((1, w, 1), np.float32)
    cv2.rectangle(img, (int(w * 0.62), int(h * 0.08)), (int(w * 0.78), int(h * 0.33)), (90, 120, 60), cv2.FILLED)
    cv2.circle(img, (int(w * 0.3), int(h * 0.1)), int(h * 0.06), (235, 245, 250), cv2.FILLED)
    for person, x_body, flip in ((giver, int(w * 0.04), False), (receiver, int(w * 0.96), True)):
        cloth = tuple(float(c) for c in person.sleeve_bgr)
        cv2.ellipse(img, (x_body, int(h * 0.85)), (int(w * 0.13), int(h * 0.55)), 0, 0, 360, cloth, cv2.FILLED)
        head = (x_body + (-1 if flip else 1) * int(w * 0.02), int(h * 0.18))
        skin = ycrcb_patch(person.skin_ycrcb, (1, 1), rng)[0, 0]
        cv2.ellipse(img, head, (int(h * 0.08), int(h * 0.11)), 0, 0, 360, tuple(float(v) for v in skin), cv2.FILLED)
        cv2.ellipse(img, (head[0], head[1] - int(h * 0.07)), (int(h * 0.085), int(h * 0.06)), 0, 180, 360, (30, 30, 40), cv2.FILLED)
    img = cv2.GaussianBlur(img, (0, 0), 2.0) * gain * tint
    img += rng.normal(0, 2.5, img.shape).astype(np.float32)
    background = np.clip(img, 0, 255).astype(np.uint8)
    return SessionScene(background, (int(w * 0.1), int(h * 0.62)), (int(w * 0.9), int(h * 0.6)), gain)


def grasp_rectangle(obj: RenderedObject, grasp: TrueGrasp, tag_margin_px: float = 6, *,
                    avoid_label: bool = True) -> np.ndarray:
    """The hand band of ``grasp`` in reference-pose pixels, 4 corners, kept off the tag label
    (``avoid_label``; an untagged object has none to keep off).

    The label is cut away along whichever axis keeps more of the band: people held objects
    without covering the tag.
    """
    x, y, w, h = cv2.boundingRect(obj.mask)
    cx = x + w / 2 + grasp.u * w
    cy = y + grasp.t * h
    span = HAND_SPAN_MM * obj.px_per_mm
    half_w, half_h = min(grasp.cover_u * w, span) / 2, min(grasp.cover_t * h, span) / 2
    x0, x1, y0, y1 = cx - half_w, cx + half_w, cy - half_h, cy + half_h
    label = obj.tag_side_px * 1.25 / 2 + tag_margin_px
    tx, ty = obj.tag_centre_px
    lx0, lx1, ly0, ly1 = tx - label, tx + label, ty - label, ty + label
    if avoid_label and x0 < lx1 and x1 > lx0 and y0 < ly1 and y1 > ly0:
        options = [(x0, x1, y0, min(y1, ly0)), (x0, x1, max(y0, ly1), y1),
                   (x0, min(x1, lx0), y0, y1), (max(x0, lx1), x1, y0, y1)]
        x0, x1, y0, y1 = max(options, key=lambda r: max(0, r[1] - r[0]) * max(0, r[3] - r[2]))
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], np.float64)


def hand_polygon(obj: RenderedObject, grasp: TrueGrasp, points: int = 24, *,
                 avoid_label: bool = True) -> np.ndarray:
    """The hand as seen from the side: the ellipse inscribed in the grasp band, reference px."""
    (x0, y0), _, (x1, y1), _ = grasp_rectangle(obj, grasp, avoid_label=avoid_label)
    t = np.linspace(0, 2 * np.pi, points, endpoint=False)
    return np.column_stack([(x0 + x1) / 2 + (x1 - x0) / 2 * np.cos(t), (y0 + y1) / 2 + (y1 - y0) / 2 * np.sin(t)])


def _to_frame(H: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return cv2.perspectiveTransform(pts.reshape(1, -1, 2).astype(np.float64), H)[0]


def draw_arm(frame: np.ndarray, shoulder, hand_centre, person: Participant, width: float) -> None:
    """A sleeved forearm from the shoulder to the hand (drawn under the object)."""
    cv2.line(frame, tuple(int(v) for v in shoulder), tuple(int(v) for v in hand_centre),
             tuple(int(c) for c in person.sleeve_bgr), max(8, int(width)), cv2.LINE_AA)


def _hand_box(polygon: np.ndarray, frame_shape: tuple[int, ...]) -> tuple[int, int, int, int] | None:
    """The frame box (x0, y0, x1, y1) a hand's outline is drawn in, None when it lies outside the frame."""
    x0, y0 = np.floor(polygon.min(axis=0)).astype(int) - 3
    x1, y1 = np.ceil(polygon.max(axis=0)).astype(int) + 3
    fh, fw = frame_shape[:2]
    x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, fw), min(y1, fh)
    return None if x1 <= x0 or y1 <= y0 else (int(x0), int(y0), int(x1), int(y1))


def draw_hand(frame: np.ndarray, polygon: np.ndarray, person: Participant, rng: np.random.Generator, *,
              noise_polygon: np.ndarray | None = None) -> None:
    """Fill the hand's outline (frame pixels) with the person's skin, soft-edged.

    The skin's grain is drawn from ``rng`` for the box of ``noise_polygon`` (default: the hand's)
    and brought to the hand's box: the tag-free twin draws each hand where it holds the object
    without a label with the draws of the hand it replaces, so that every later draw, and so every
    later pose, is the tagged twin's."""
    box, noise_box = _hand_box(polygon, frame.shape), _hand_box(polygon if noise_polygon is None else noise_polygon,
                                                                frame.shape)
    if box is None or noise_box is None:
        return
    x0, y0, x1, y1 = box
    mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(mask, [np.round(polygon - (x0, y0)).astype(np.int32)], 255, cv2.LINE_AA)
    alpha = mask.astype(np.float32)[..., None] / 255
    nx0, ny0, nx1, ny1 = noise_box
    skin = ycrcb_patch(person.skin_ycrcb, (ny1 - ny0, nx1 - nx0), rng)
    if skin.shape[:2] != mask.shape:
        skin = cv2.resize(skin, (mask.shape[1], mask.shape[0]), interpolation=cv2.INTER_LINEAR)
    skin = skin.astype(np.float32)
    region = frame[y0:y1, x0:x1].astype(np.float32)
    frame[y0:y1, x0:x1] = np.clip(region * (1 - alpha) + skin * alpha, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class FramePose:
    """Where the object is in one frame and who holds it."""

    tag_xy: tuple[float, float]
    rotation: float                 # degrees
    scale: float                    # frame px per reference px
    perspective: tuple[float, float]
    giver_holds: bool
    receiver_holds: bool
    motion_px: float                # horizontal motion blur length


def render_frame(scene: SessionScene, obj: RenderedObject, pose: FramePose, giver: Participant,
                 receiver: Participant, giver_grasp: TrueGrasp, receiver_grasp: TrueGrasp,
                 rng: np.random.Generator, *, tagged: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """One unmirrored BGR frame; also returns the homography reference -> frame. ``tagged``
    false draws the object without its tag's label (:meth:`RenderedObject.as_photographed`; a
    real reference photograph keeps it) and the hands free of the label's pull."""
    frame = scene.background.copy()
    H = similarity_homography(np.radians(pose.rotation), pose.scale, obj.tag_centre_px,
                              pose.tag_xy, pose.perspective)
    seen = obj.as_photographed(tagged)
    hands = []
    for holds, person, grasp, shoulder in ((pose.giver_holds, giver, giver_grasp, scene.giver_shoulder),
                                           (pose.receiver_holds, receiver, receiver_grasp, scene.receiver_shoulder)):
        if holds:
            hands.append((person, _to_frame(H, hand_polygon(obj, grasp, avoid_label=tagged)),
                          _to_frame(H, hand_polygon(obj, grasp)), shoulder))
    for person, poly, _, shoulder in hands:
        draw_arm(frame, shoulder, poly.mean(axis=0), person, 60 * pose.scale * person.hand_scale)
    frame = paste_warped(frame, seen.image, seen.alpha, H)
    for person, poly, labelled, _ in hands:
        draw_hand(frame, poly, person, rng, noise_polygon=labelled)
    _camera_effects(frame, pose, rng)
    return frame, H


def _camera_effects(frame: np.ndarray, pose: FramePose, rng: np.random.Generator) -> None:
    """Sensor softness, motion blur and noise, applied in a window around the action."""
    fh, fw = frame.shape[:2]
    cx, cy = int(pose.tag_xy[0]), int(pose.tag_xy[1])
    x0, x1 = max(cx - 450, 0), min(cx + 450, fw)
    y0, y1 = max(cy - 350, 0), min(cy + 350, fh)
    if x1 <= x0 or y1 <= y0:
        return
    window = frame[y0:y1, x0:x1].astype(np.float32)
    window = cv2.GaussianBlur(window, (0, 0), 0.7)
    if pose.motion_px >= 2:
        k = int(pose.motion_px) | 1
        window = cv2.filter2D(window, -1, np.full((1, k), 1.0 / k, np.float32))
    window += 2.0 * rng.standard_normal(window.shape, dtype=np.float32)
    frame[y0:y1, x0:x1] = np.clip(window, 0, 255).astype(np.uint8)
