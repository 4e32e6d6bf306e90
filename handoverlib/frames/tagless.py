"""Tag-free observation of known objects (issue 41): which object is held in the ROI, and its pose.

The tag path (:func:`handoverlib.frames.extract.locate_object`) reads the object's identity and
pose off its AprilTag. The recordings of new objects carry no tag, so this module finds a known
object from its reference photograph alone, **never from the label's pixels**: the label's area
(the tag square, its quiet zone and slack: :func:`label_region`) is left out of every colour
statistic, and its shape either comes from the caller (``silhouettes``: the references' masks
with the label taken off by :func:`handoverlib.frames.objects.untagged_silhouette`) or, by
default, the label's area is "don't care" in the alignment and the score: neither object nor
background.

Segment method (``TaglessConfig.method = "segment"``, the default)
----------------------------------------------------------------
A recording's camera does not move, so the study extraction gives each session's background
(:func:`~handoverlib.frames.background.median_background` of frames spread over it) and the
object is looked for in what stands out of it:

1. **Segmentation** (:func:`~handoverlib.frames.background.foreground_parts`): the foreground
   less the hands (skin colour) and the arms (the colours the foreground shows on the search
   window's border, in parts that reach it: the arms come into the handover from outside it,
   a blade of a sleeve's colour beyond the hand does not), opened by 3 x 3, is the object's
   mask. A recording's foreground is grown from ``segment_threshold`` down to
   ``segment_grow_threshold`` (hysteresis: glass on a wall of nearly its colour stands out at
   its edges only).
2. **Starts.** Every object at the mask's principal axis (both ends; a round object, or any
   object in a round mask, every ``360 / round_turns`` deg: the scissors' rings say nothing of
   its blade's direction), its centroid at the mask's or moved along the object's own axis
   (``SEGMENT_SHIFTS``: a hand over one end moves the mask's centroid), at the middle of
   ``segment_scales``; the best two starts of the ``segment_objects`` best objects go on.
3. **Score and refinement.** A pose scores ``sqrt(precision x coverage)``: ``precision`` the
   share of the reference's sample points (the label left out) that land on the mask in the
   reference's colour (a hand over a point neither counts for nor against it), ``coverage`` the
   share of the mask the silhouette, grown by ``SEGMENT_RIM`` px, covers. The colours are also
   compared as the reference blended with the background by the opacity that fits them best
   (at least ``segment_min_opacity``): glass shows the room through it. Each start is refined by
   a pattern search over position, rotation and scale (within ``segment_scales``); the best is
   moved along its axis by ``POLISH_SHIFTS`` and refined again (the starts lie a quarter of a
   half length apart, and a thin tool's refinement stops where its wide part meets a hand).
4. **Decision.** Below ``segment_min_score``: ``no-object-found``; another object within
   ``segment_object_margin``, or the best pose turned by a half turn within
   ``segment_turn_margin``: ``ambiguous-pose``. An object that looks the same turned by a half
   turn on its own reference photograph (the box) has no end to tell: it is given the turn
   within +-90 deg of its reference's (a convention, counted in the research log).
5. **Tracking.** The previous frame's object refined from its pose (its scale moved by
   ``TRACK_SCALE_STEP`` at most: a thin tool with a hand over one end holds its scale poorly,
   and a track's scale drifted by up to 15 %) is kept at ``segment_track_score``, with its end
   unless the half turn scores better by more than ``segment_turn_margin`` (an end does not flip
   between frames; hands over both ends hide what tells them apart).

A single shot (the real shots, the figure frames) has no other frames to make a background of:
its room is estimated from the shot itself
(:func:`~handoverlib.frames.background.room_background`: the median over a square twice as
wide as the largest known object, which an object covers less than half of; too rough to grow
the foreground into), and
``occluded`` pixels (a label painted over) count as a hand's. What stands out of that room holds
more than the object (the room's texture and edges, things lying about), so each of its
``SHOT_GROUPS`` largest groups (parts within ``SHOT_LINK`` of the largest half length of one
another, or joined by a hand: :func:`~handoverlib.frames.background.largest_groups`) is searched
as above, every object started at ``SHOT_TURNS`` turns and shifted along its axis by
``SHOT_SHIFTS`` (no track, and its mask's axis need not be its own); the group whose best pose
scores most decides.

Colour method (``TaglessConfig.method = "colour"``)
-------------------------------------------------
1. **Colour evidence.** Each reference's object colours (CIE Lab, 8x16x16 bins, spread by one bin
   for lighting) give, in a window round the ROI, the Swain-Ballard ratio map
   ``P(object | colour) = min(1, p_obj(c) * expected_area / window_count(c))``: the share of the
   window's pixels of that colour the object can account for.
2. **Coarse pose.** The ratio map's strongest object-sized blob is followed by mean shift; its
   weighted second moments give the axis (mod 180 deg) of elongated objects, whose two ends are
   both tried; a round or square object is tried every 45 deg. The scale starts at the prior.
3. **Silhouette alignment.** :func:`cv2.findTransformECC` aligns the untagged silhouette (template,
   its background 0 like the wall's evidence; ``inputMask`` masks the frame, so it is not used) with the ratio map, first
   ``MOTION_EUCLIDEAN``, then ``MOTION_AFFINE`` projected to the nearest similarity (rotation,
   uniform scale, shift). Silhouettes, not grey values, are aligned: the modelled objects and the
   thin tools are textureless, and an object's edge against the background is all there is.
4. **Score and decision.** A pose scores the harmonic mean of the colour evidence inside the
   warped silhouette (how much of it looks like the object) and the share of the evidence near
   it that the silhouette explains. The best object wins; below ``min_score`` the frame is a
   ``no-object-found`` miss; when the pose turned by 180 deg (and, for round objects, by any of the
   tried turns) scores within ``ambiguity_margin`` of the best, ``ambiguous-pose``.
5. **Tracking.** With the previous frame's pose, its object is aligned from that pose first and
   kept when it scores ``track_min_score``; otherwise the frame is searched afresh (re-identified).

Template method (``TaglessConfig.method = "template"``)
------------------------------------------------------
The twin's (and an untagged recording's) object is its reference image warped by a similarity,
so the reference's *appearance* is matched, never the label's: the template is the reference's
weighted Lab (``L * lightness_weight``, a, b) on its untagged silhouette
(:func:`~handoverlib.frames.objects.untagged_silhouette`) less the label's area
(:func:`label_region`, eroded by a pixel for the soft rim).

1. **Coarse.** Per object, a pyramid of templates turned every ``template_step_deg`` at each of
   ``template_scales``, at ``1 / coarse_step`` resolution; ``cv2.matchTemplate(TM_SQDIFF, mask=)``
   over the search window gives each template's best place; those places are ranked by the
   robust score (below) on a blurred window, and the best ``template_candidates`` (at most two
   per object, distinct poses) are refined.
2. **Refine.** A pattern search over position, rotation and scale at full resolution (steps
   halved down to 0.25 px, 0.25 deg, 0.4 %), on sample points of the reference (~1.5 frame px
   apart) bilinearly sampled from the window.
3. **Score.** ``agree^(1 - w) * contrast^w`` (``w = template_contrast``): ``agree`` the mean ``exp(-d^2 / 2 tol^2)`` of the
   colour distance inside the silhouette (robust to the hands: an occluded pixel counts 0, not
   a large error), ``contrast`` the mean of ``1 - exp(-d^2 / 2 tol^2)`` in a band just outside it
   against the object's nearest colour (a part of an object inside a larger one of the same
   colour, or a grey object on the wall, scores low).
4. **Misses.** Below ``template_min_score``: ``no-object-found``; the pose turned by a half turn
   (refined) within ``template_turn_margin`` or another overlapping object within
   ``template_margin``: ``ambiguous-pose``.
5. **Tracking.** With ``previous``, its object alone is matched within ``template_track_deg`` and
   ``template_track_px`` of it and refined; kept at ``template_track_score``, else a full search.

What each method measured is in the research log (``docs/research-log.md``, issue 41).

Hard cases
----------
* Thin textureless tools (pen, scalpel, knife): only their colour and outline exist. The segment
  method's coverage counts a rim round the silhouette (a thin tool's mask is wider than the tool:
  the camera's blur), a metal blade of the room's colour counts neither for nor against a pose,
  a part of a sleeve's colour beyond the hand stays the object's (the arms are the parts that
  reach the window's border) and a track holds its scale. The colour map keeps thin structures
  (no erosion), the blob search window is sized from the object's own width, and the axis from
  moments is precise for them (long and thin).
* Glass: the segment method compares it as its reference blended with the background behind
  it (its opacity fitted per pose); where it does not stand out of the background at all the
  frame is a ``no-object-found`` miss, never a guess. The colour method locates it only where its
  rim/tint differs from the background in Lab.
* Symmetric objects (the box is symmetric under a half turn): ``ambiguous-pose`` by the colour
  and template methods; the segment method gives them the turn nearest their reference's.

Conventions
-----------
Frames are unmirrored BGR ``uint8`` (x right, y down, px). ``homography`` maps reference-image px
to frame px; ``rotation`` is ``object_rotation(H, tag_centre, H(tag_centre), "corrected")`` in
radians, exactly the quantity the tag path reports.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from collections.abc import Mapping, Sequence
from typing import Literal

import cv2
import numpy as np

from handoverlib.config import Validated, bounded
from handoverlib.errors import SettingsError
from handoverlib.frames.background import (ForegroundParts, blurred_lab, foreground_parts, largest_groups,
                                          room_background, weighted_lab)
from handoverlib.frames.extract import Detector, ExtractionConfig, FrameAnalysis, Rejection, RejectionReason, analyse_frame
from handoverlib.frames.grasp import SkinRange
from handoverlib.frames.geometry import object_rotation
from handoverlib.frames.objects import ReferenceObject, label_region, untagged_silhouette
from handoverlib.frames.tags import Roi, TagDetection

NO_OBJECT_FOUND = RejectionReason.NO_OBJECT_FOUND.value
AMBIGUOUS_POSE = RejectionReason.AMBIGUOUS_POSE.value
FRAME_TOO_SMALL = RejectionReason.FRAME_TOO_SMALL.value
#: Where the segment method starts an object's centroid: the mask's, and moved along its axis by
#: these fractions of the object's half length (what of it a hand hides shifts the mask's centroid).
SEGMENT_SHIFTS = (0.0, -0.25, 0.25, -0.5, 0.5)
#: The same in a single shot, which is not tracked and may hide more of an object (a part the
#: room's colour, seen nowhere else to tell it).
SHOT_SHIFTS = SEGMENT_SHIFTS + (-0.75, 0.75)
#: Most a tracked pose's scale moves from the previous frame's, as a share of it.
TRACK_SCALE_STEP = 0.02
#: Shifts of a search's best pose along its axis (shares of the object's half length) refined again.
POLISH_SHIFTS = (-0.15, 0.15)
#: Frame px round a silhouette that count as covered by it (a mask's edge is blurred by the
#: camera and its JPEG: a thin tool's mask is wider than the tool).
SEGMENT_RIM = 1.5
#: In a single shot, the object's parts are those within this fraction of the largest object's
#: half length of one another (a part the room's colour splits it; specks of the room lie farther).
SHOT_LINK = 0.02
#: Groups of what stands out of a single shot's room searched, the largest first.
SHOT_GROUPS = 4
#: Turns every object is started at in a single shot (a thin or two-part object's pose is found
#: from within about 10 deg of it).
SHOT_TURNS = 16


@dataclass(frozen=True)
class TaglessConfig(Validated):
    """Every setting of :class:`TaglessLocator`, with its default.

    Attributes
    ----------
    search_margin : int
        Frame px added round the ROI on each side to form the search window (default 110: an
        object whose tag place is inside the ROI reaches about that far out).
    coarse_step : int
        Downscaling of the window for the blob search (default 4).
    fine_step : int
        Downscaling of the window for the alignment and the score (default 2).
    prior_scale : float
        Expected reference px -> frame px scale (default 0.58, the Kinect's view at arm's length).
    scale_range : tuple of float
        Scales accepted after alignment (default 0.40-0.80); outside it the Euclidean pose is kept.
    colour_bins : tuple of int
        Lab bins (L, a, b) of the colour model (default 8, 16, 16).
    colour_spread : int
        Bins each reference colour is spread over on each side, for lighting (default 1).
    visible_share : float
        Share of the object expected unoccluded when forming the ratio map (default 0.8).
    candidates : int
        Objects aligned per searched frame, the strongest by colour evidence (default 5).
    round_turns : int
        Starting turns tried for an object whose silhouette is not elongated (default 8).
    elongation : float
        Ratio of the silhouette's principal axes above which it counts as elongated (default 1.6).
    ecc_iterations : int
        Iterations of each ECC stage (default 40).
    ecc_epsilon : float
        ECC convergence threshold (default 1e-4).
    min_score : float
        Smallest score (0-1) accepted as the object (default 0.35).
    ambiguity_margin : float
        A different turn scoring within this of the best makes the pose ambiguous (default 0.04).
    ambiguity_degrees : float
        Turns closer than this to the best are the same pose, not a rival (default 25).
    track_min_score : float
        Score at which a frame aligned from the previous pose is kept without a search (default 0.55).
    colour_tolerance : float
        Lab distance (8-bit Lab units) at which a pixel's colour agreement with the reference
        pixel it is aligned with falls to exp(-1/2) (default 22).
    lightness_weight : float
        Weight of L against a and b in that distance (default 0.5: lighting moves L most).
    refine : bool
        Run the ECC silhouette alignment (stage 3). Default False: it drifts onto arms and hands
        (the research log); the pose is then the coarse one (moments, the prior scale), scored
        as in stage 4.
    method : {"segment", "colour", "template"}
        ``"segment"`` (default): the object is what stands out of the recording's background,
        less the hands and arms (see "Segment method" in the module docstring); without a
        background (a single shot) the room is estimated from the shot itself. ``"colour"``: the method
        above. ``"template"``: masked appearance matching of the reference image (see
        "Template method"): more precise on the twin than colour, but under 1 frame/s.
    template_scales : tuple of float
        Reference px -> frame px scales of the coarse template pyramid (default 0.56, 0.615, 0.67:
        the twin's tag_px 31-38 over the references' 56 px tag side).
    template_step_deg : float
        Rotation step of the coarse pyramid (default 10).
    template_objects : int
        Objects searched per frame, the strongest by colour evidence; >= the library: all (default 100).
    template_candidates : int
        Coarse poses refined per searched frame, at most two per object (default 12).
    template_tolerance : float
        Weighted-Lab distance at which a pixel's agreement falls to exp(-1/2) (default 10).
    template_lightness : float
        Weight of L against a and b in the template method's colour distance (default 0.5: the
        scene's lighting moves L most; 1 lost the twin's true poses).
    template_contrast : float
        Exponent of the band's contrast in the score; the inside agreement's is 1 minus it (default 0.5; 1/3 gave smaller end-to-end margins on the twin).
    template_ring : float
        Width (frame px) of the band outside the silhouette that must differ from the object (default 4).
    template_min_score : float
        Smallest refined score accepted (default 0.45); below it ``no-object-found``.
    template_margin : float
        Another object overlapping the best pose and scoring within this of it makes the frame
        ``ambiguous-pose`` (default 0.02).
    template_turn_margin : float
        The object turned by more than ``ambiguity_degrees`` (its half turn, refined, or another
        candidate) scoring within this of the best makes the frame ``ambiguous-pose``, also when
        tracking (default 0.06: on the twin's unoccluded asymmetric objects the true end beat the
        half turn by 0.12-0.59; wrong ends were chosen with a hand over one end, at 0.02).
    template_track_score : float
        Score at which a pose tracked from the previous one is kept without a search (default 0.55).
    template_track_deg, template_track_px : float, int
        Rotation (deg) and position (frame px) searched round the previous pose (default 15, 60).
    segment_threshold : float
        ``"segment"``: weighted-Lab distance from the background above which a pixel stands out
        (default 15; the twin's sensor noise is about 3).
    segment_grow_threshold : float
        With a recording's background, a pixel above this distance joined to one above
        ``segment_threshold`` stands out too (hysteresis; default 8; at or above it: no
        growing). Glass on a wall of nearly its colour stands out at its edges only: on the
        default tag-free twin's greenish and grey walls the glass was 9-11 from the room. A single
        shot, whose room is estimated from itself, is not grown.
    segment_border : int
        Width (px) of the search window's border whose foreground colours are the arms' (default
        6; 0: no arms, as in a shot of an object on its own).
    segment_shadow_chroma : float
        A pixel darker than the background whose a and b lie within this of the background's
        is a shadow on it, not the object (8-bit Lab units; default 0: no shadows). For an object
        lying on a surface under a lamp, whose shadow falls beside it (the real shots: 10, a
        shadow moving a surface's a and b towards grey by up to its own chroma, about 13 for the
        thesis's dark mat). A held object's shadow falls on the wall, away from it, and on the
        twin 10 took dark objects on the beige wall for shadows (recall 0.77 -> 0.62, the
        research log).
    segment_min_area : int
        Smallest part (px) of the object's mask kept (default 40).
    segment_objects : int
        Objects whose poses are refined, those whose best start scores most (default 3).
    segment_points : int
        Mask pixels sampled for the coverage, and about as many of each reference's sample
        points for the colour precision (default 600).
    segment_tolerance : float
        Weighted-Lab distance at which a point's colour agreement falls to exp(-1/2) (default 10).
    segment_scales : tuple of float
        Reference px -> frame px scales a pose may take (default 0.52-0.72: the twin's 0.56-0.67
        and some slack).
    segment_min_score : float
        Smallest score accepted (default 0.65: on in-ROI frames of the ci and default twins it
        kept 0.97 or more of the poses within 10 deg of the truth and half of the others); below it
        ``no-object-found``.
    segment_object_margin : float
        Another object scoring within this of the best makes the frame ``ambiguous-pose`` (default 0.02).
    segment_turn_margin : float
        The best pose turned by a half turn (refined) scoring within this of it makes the frame
        ``ambiguous-pose`` (default 0.01).
    segment_track_score : float
        Score at which the previous frame's object, refined from its pose, is kept without a
        search (default 0.6).
    segment_colour_shift : float
        Largest shift of each weighted-Lab channel fitted per pose between the frame's colours
        on the mask and the reference's (their median difference): a frame lit otherwise than
        the reference was photographed (default 0: none, the twin's references are in its own
        light; the thesis's figure frames: 30, their hammer 26 darker in weighted L than its
        reference on the lamp-lit mat).
    segment_min_opacity : float
        Least opacity a see-through object (glass) is fitted with: a pose's colours are also
        compared as the reference blended with the background by the opacity that fits them
        best (default 0.3; 1: every object opaque).
    segment_background_frames : int
        Frames of a session, evenly spread, whose median is its background in the study
        extraction (default 25).
    """

    search_margin: int = bounded(110, min=0, max=2000)
    coarse_step: int = bounded(4, min=1, max=32)
    fine_step: int = bounded(2, min=1, max=32)
    prior_scale: float = bounded(0.58, above=0, max=10)
    scale_range: tuple[float, float] = bounded((0.40, 0.80), above=0, max=10)
    colour_bins: tuple[int, int, int] = bounded((8, 16, 16), min=1, max=64)
    colour_spread: int = bounded(1, min=0, max=8)
    visible_share: float = bounded(0.8, above=0, max=1)
    candidates: int = bounded(5, min=1, max=100)
    round_turns: int = bounded(8, min=1, max=360)
    elongation: float = bounded(1.6, min=1, max=100)
    ecc_iterations: int = bounded(40, min=1, max=10_000)
    ecc_epsilon: float = bounded(1e-4, above=0, max=1)
    min_score: float = bounded(0.35, min=0, max=1)
    ambiguity_margin: float = bounded(0.04, min=0, max=1)
    ambiguity_degrees: float = bounded(25.0, min=0, max=180)
    track_min_score: float = bounded(0.55, min=0, max=1)
    colour_tolerance: float = bounded(22.0, above=0, max=500)
    refine: bool = False
    lightness_weight: float = bounded(0.5, min=0, max=10)
    method: Literal["colour", "template", "segment"] = "segment"
    template_scales: tuple[float, ...] = bounded((0.56, 0.615, 0.67), above=0, max=10)
    template_step_deg: float = bounded(10.0, above=0, max=90)
    template_objects: int = bounded(100, min=1, max=100)
    template_candidates: int = bounded(12, min=1, max=100)
    template_tolerance: float = bounded(10.0, above=0, max=500)
    template_ring: float = bounded(4.0, above=0, max=50)
    template_lightness: float = bounded(0.5, min=0, max=10)
    template_contrast: float = bounded(0.5, min=0, max=1)
    template_min_score: float = bounded(0.45, min=0, max=1)
    template_margin: float = bounded(0.02, min=0, max=1)
    template_turn_margin: float = bounded(0.06, min=0, max=1)
    template_track_score: float = bounded(0.55, min=0, max=1)
    template_track_deg: float = bounded(15.0, min=0, max=180)
    template_track_px: int = bounded(60, min=0, max=2000)
    segment_threshold: float = bounded(15.0, above=0, max=500)
    segment_grow_threshold: float = bounded(8.0, above=0, max=500)
    segment_border: int = bounded(6, min=0, max=200)
    segment_shadow_chroma: float = bounded(0.0, min=0, max=100)
    segment_min_area: int = bounded(40, min=1, max=1_000_000)
    segment_objects: int = bounded(3, min=1, max=100)
    segment_points: int = bounded(600, min=10, max=100_000)
    segment_tolerance: float = bounded(10.0, above=0, max=500)
    segment_scales: tuple[float, float] = bounded((0.52, 0.72), above=0, max=10)
    segment_min_score: float = bounded(0.65, min=0, max=1)
    segment_object_margin: float = bounded(0.02, min=0, max=1)
    segment_turn_margin: float = bounded(0.01, min=0, max=1)
    segment_track_score: float = bounded(0.6, min=0, max=1)
    segment_colour_shift: float = bounded(0.0, min=0, max=255)
    segment_min_opacity: float = bounded(0.3, above=0, max=1)
    segment_background_frames: int = bounded(25, min=3, max=10_000)

    def check(self):
        for name in ("scale_range", "segment_scales"):
            low, high = getattr(self, name)
            if low > high:
                raise SettingsError(f"tagless {name} {(low, high)} runs backwards")


@dataclass(frozen=True)
class TaglessPose:
    """A located object.

    Attributes
    ----------
    tag_id : int
        Library key of the object (its tag id in the thesis's ``objects.db``).
    homography : ndarray, shape (3, 3)
        Reference-image px -> frame px (a similarity), normalised so ``H[2, 2] == 1``.
    rotation : float
        In-plane rotation, radians in (-pi, pi], the ``"corrected"`` convention of
        :func:`~handoverlib.frames.geometry.object_rotation` (positive turns +x towards +y).
    score : float
        The pose's score, 0-1 (see the module docstring).
    """

    tag_id: int
    homography: np.ndarray
    rotation: float
    score: float

    @property
    def rotation_degrees(self) -> float:
        return float(np.degrees(self.rotation))


@dataclass(frozen=True)
class TaglessMiss:
    """No pose: ``reason`` is ``"no-object-found"``, ``"ambiguous-pose"`` or ``"frame-too-small"``."""

    reason: str
    detail: str = ""


@dataclass(frozen=True)
class _Reference:
    """What is precomputed of one reference object (template px = reference px * ``scale``)."""

    tag_id: int
    colour: np.ndarray            # normalised, spread Lab histogram (flattened bins)
    area: float                   # untagged silhouette area, reference px^2
    template: np.ndarray = field(repr=False)      # float32 silhouette at template scale
    support: np.ndarray = field(repr=False)       # uint8 inputMask: silhouette plus a background band
    care: np.ndarray = field(repr=False)          # float32 1 where the template is known (0: the label)
    lab: np.ndarray = field(repr=False)           # float32 Lab of the reference at template scale
    layout: np.ndarray = field(repr=False)        # bool: template px whose colour is compared (no label)
    scale: float                  # reference px -> template px
    centre: np.ndarray            # silhouette centroid, reference px
    axis: float                   # principal axis angle, radians
    elongated: bool
    half_length: float            # largest centroid -> silhouette distance, reference px
    width: float                  # area / length, reference px
    tag_centre: np.ndarray


def _lab_index(image: np.ndarray, bins: tuple[int, int, int]) -> np.ndarray:
    lab = cv2.cvtColor(image, cv2.COLOR_BGR2LAB)
    idx = (lab[..., 0].astype(np.int32) * bins[0]) >> 8
    idx = idx * bins[1] + ((lab[..., 1].astype(np.int32) * bins[1]) >> 8)
    return idx * bins[2] + ((lab[..., 2].astype(np.int32) * bins[2]) >> 8)


def _spread(hist: np.ndarray, bins: tuple[int, int, int], reach: int) -> np.ndarray:
    """The normalised histogram, each bin raised to the largest within ``reach`` bins (a colour
    shifted by lighting into a neighbouring bin keeps its object's share)."""
    h = hist.reshape(bins) / max(hist.sum(), 1e-12)
    if reach > 0:
        from scipy.ndimage import maximum_filter
        h = maximum_filter(h, size=2 * reach + 1, mode="constant")
    return h.ravel()


def _similarity(A: np.ndarray) -> np.ndarray:
    """The 2x3 similarity nearest (polar decomposition) to the 2x3 affine ``A``."""
    M = A[:, :2]
    u, s, vt = np.linalg.svd(M)
    R = u @ vt
    if np.linalg.det(R) < 0:                       # a mirror is not a pose
        u[:, -1] *= -1
        R = u @ vt
    scale = float(np.sqrt(abs(np.linalg.det(M))))
    return np.column_stack([scale * R, A[:, 2]])


def _to3(A: np.ndarray) -> np.ndarray:
    return np.vstack([A, [0.0, 0.0, 1.0]])


class TaglessLocator:
    """Finds a known, untagged object held in the ROI of an unmirrored frame.

    Built once per process: the references' colour models, silhouettes and moments are computed
    here.

    Parameters
    ----------
    objects : Mapping of int to ReferenceObject
        The reference objects by tag id (an :class:`~handoverlib.frames.objects.ObjectLibrary`).
        Their images and masks are used without the tag's label.
    config : TaglessConfig
    roi : Roi
        The handover region of interest (the object is searched in it plus ``search_margin``).
    silhouettes : Mapping of int to ndarray, optional
        Untagged 0/255 silhouettes by tag id, reference px
        (:func:`handoverlib.frames.objects.untagged_silhouette` of each mask); None: each mask
        with its label's area left out of the alignment and the score.
    """

    def __init__(self, objects: Mapping[int, ReferenceObject], config: TaglessConfig = TaglessConfig(),
                 roi: Roi = Roi(), silhouettes: Mapping[int, np.ndarray] | None = None):
        self.config, self.roi = config, roi
        self.references: dict[int, _Reference] = {}
        for tag_id, obj in objects.items():
            given = None if silhouettes is None else silhouettes.get(int(tag_id))
            ref = self._prepare(int(tag_id), obj, given)
            if ref is not None:
                self.references[int(tag_id)] = ref
        if not self.references:
            raise ValueError("no reference object with a usable silhouette")
        self.templates: dict[int, _Template] = {}
        if config.method in ("template", "segment"):
            for tag_id, obj in objects.items():
                if int(tag_id) not in self.references:
                    continue
                given = None if silhouettes is None else silhouettes.get(int(tag_id))
                tpl = self._prepare_template(int(tag_id), obj, given)
                if tpl is not None:
                    self.templates[int(tag_id)] = tpl
        if config.method == "segment":
            rim = max(0, int(round(SEGMENT_RIM / float(np.mean(config.segment_scales)))))
            grow = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * rim + 1, 2 * rim + 1))
            self.templates = {t: _sparse(replace(tpl, symmetric=self._half_turn_symmetric(tpl, objects[t].image),
                                                 cover=cv2.dilate(tpl.silhouette, grow)), config.segment_points)
                              for t, tpl in self.templates.items()}

    # ------------------------------------------------------------------ references
    def _prepare(self, tag_id: int, obj: ReferenceObject, given: np.ndarray | None) -> _Reference | None:
        cfg = self.config
        binary = np.where(obj.mask > 127, 255, 0).astype(np.uint8)
        label = label_region(binary.shape, obj.tag_corners)
        if given is not None:
            silhouette = np.where(np.asarray(given) > 127, 255, 0).astype(np.uint8)
            care = np.full(binary.shape, 255, np.uint8)
        else:
            silhouette = np.where(label > 0, 0, binary).astype(np.uint8)
            care = 255 - label
        colour_px = (silhouette > 0) & (label == 0) & (binary > 0)
        if colour_px.sum() < 20:
            return None
        index = _lab_index(obj.image, cfg.colour_bins)[colour_px]
        n_bins = int(np.prod(cfg.colour_bins))
        colour = _spread(np.bincount(index, minlength=n_bins).astype(np.float64), cfg.colour_bins, cfg.colour_spread)
        m = cv2.moments(silhouette, binaryImage=True)
        area = float(m["m00"])
        centre = np.array([m["m10"] / area, m["m01"] / area])
        mu20, mu02, mu11 = m["mu20"] / area, m["mu02"] / area, m["mu11"] / area
        axis = 0.5 * np.arctan2(2 * mu11, mu20 - mu02)
        common = np.sqrt(max(((mu20 - mu02) / 2) ** 2 + mu11 ** 2, 0.0))
        l1, l2 = (mu20 + mu02) / 2 + common, max((mu20 + mu02) / 2 - common, 1e-9)
        ys, xs = np.nonzero(silhouette)
        half_length = float(np.sqrt(((xs - centre[0]) ** 2 + (ys - centre[1]) ** 2).max()))
        scale = cfg.prior_scale / cfg.fine_step
        size = (int(round(obj.mask.shape[1] * scale)), int(round(obj.mask.shape[0] * scale)))
        template = cv2.resize(silhouette, size, interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        band = max(3, int(round(0.25 * area / (2 * half_length) * scale)) + 2)
        support = cv2.dilate((template > 0.05).astype(np.uint8) * 255,
                             cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * band + 1, 2 * band + 1)))
        care_t = (cv2.resize(care, size, interpolation=cv2.INTER_AREA) > 250).astype(np.float32)
        support = np.where(care_t > 0, support, 0).astype(np.uint8)
        lab = cv2.cvtColor(cv2.resize(obj.image, size, interpolation=cv2.INTER_AREA), cv2.COLOR_BGR2LAB).astype(np.float32)
        colour_t = cv2.resize(colour_px.astype(np.uint8) * 255, size, interpolation=cv2.INTER_AREA)
        layout = cv2.erode((colour_t > 250).astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
        if layout.sum() < 10:
            layout = colour_t > 127
        return _Reference(tag_id, colour, area, template, support, care_t, lab, layout, scale, centre, float(axis),
                          bool(np.sqrt(l1 / l2) > cfg.elongation), half_length,
                          area / (2 * half_length), np.asarray(obj.tag_centre, np.float64))

    # ------------------------------------------------------------------ evidence
    def _window(self, frame: np.ndarray) -> tuple[int, int, int, int]:
        x0, y0, x1, y1 = self.roi.bounds(frame.shape)
        m = self.config.search_margin
        rows, cols = frame.shape[:2]
        return max(x0 - m, 0), max(y0 - m, 0), min(x1 + m, cols), min(y1 + m, rows)

    def _evidence(self, index: np.ndarray, ref: _Reference, step: int) -> np.ndarray:
        """The ratio map P(object | colour) of one reference on a window's colour index image."""
        counts = np.bincount(index.ravel(), minlength=ref.colour.size).astype(np.float64)
        expected = ref.area * self.config.prior_scale ** 2 * self.config.visible_share / step ** 2
        ratio = np.minimum(ref.colour * expected / np.maximum(counts, 1.0), 1.0).astype(np.float32)
        return ratio[index]

    # ------------------------------------------------------------------ poses
    def _frame_homography(self, W: np.ndarray, ref: _Reference, origin: tuple[int, int]) -> np.ndarray:
        step = self.config.fine_step
        H = (np.array([[step, 0, origin[0]], [0, step, origin[1]], [0, 0, 1.0]]) @ _to3(W)
             @ np.diag([ref.scale, ref.scale, 1.0]))
        return H / H[2, 2]

    def _window_affine(self, H: np.ndarray, ref: _Reference, origin: tuple[int, int]) -> np.ndarray:
        step = self.config.fine_step
        W = (np.array([[1 / step, 0, -origin[0] / step], [0, 1 / step, -origin[1] / step], [0, 0, 1.0]]) @ H
             @ np.diag([1 / ref.scale, 1 / ref.scale, 1.0]))
        return _similarity((W / W[2, 2])[:2])

    def _initial(self, ref: _Reference, centre_fine: np.ndarray, theta: float) -> np.ndarray:
        """Window affine placing the silhouette's centroid at ``centre_fine`` turned by ``theta``."""
        c, s = np.cos(theta), np.sin(theta)
        R = np.array([[c, -s], [s, c]])
        t = centre_fine - R @ (ref.centre * ref.scale)
        return np.column_stack([R, t]).astype(np.float32)

    def _align(self, ref: _Reference, evidence: np.ndarray, W0: np.ndarray) -> np.ndarray:
        cfg = self.config
        if not cfg.refine:
            return np.asarray(W0, np.float64)
        criteria = (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, cfg.ecc_iterations, cfg.ecc_epsilon)
        W = W0.astype(np.float32).copy()
        try:
            # inputMask masks the *input* (frame) image, not the template: the template's own
            # background (0) is compared with the window's evidence, the wall's being near 0
            _, W = cv2.findTransformECC(ref.template, evidence, W, cv2.MOTION_EUCLIDEAN, criteria, None, 5)
        except cv2.error:
            return W0
        try:
            _, A = cv2.findTransformECC(ref.template, evidence, W.copy(), cv2.MOTION_AFFINE, criteria, None, 5)
            S = _similarity(A.astype(np.float64))
            scale = np.sqrt(abs(np.linalg.det(S[:, :2]))) * cfg.prior_scale
            if cfg.scale_range[0] <= scale <= cfg.scale_range[1]:
                return S
        except cv2.error:
            pass
        return W.astype(np.float64)

    def _layout(self, ref: _Reference, lab: np.ndarray, W: np.ndarray) -> float:
        """Mean agreement (0-1) of the frame's colours with the reference pixels they are aligned with."""
        cfg = self.config
        size = (ref.template.shape[1], ref.template.shape[0])
        seen = cv2.warpAffine(lab, W.astype(np.float64), size, flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        d = seen[ref.layout] - ref.lab[ref.layout]
        d[:, 0] *= cfg.lightness_weight
        return float(np.exp(-0.5 * (d ** 2).sum(axis=1) / cfg.colour_tolerance ** 2).mean())

    def _score(self, ref: _Reference, evidence: np.ndarray, W: np.ndarray, lab: np.ndarray) -> float:
        """The pose's score: sqrt(silhouette F-measure x colour layout agreement), 0-1."""
        f = self._fmeasure(ref, evidence, W)
        return float(np.sqrt(max(f, 0.0) * self._layout(ref, lab, W))) if f > 0 else 0.0

    def _fmeasure(self, ref: _Reference, evidence: np.ndarray, W: np.ndarray) -> float:
        h, w = evidence.shape
        placed = cv2.warpAffine(ref.template, W.astype(np.float64), (w, h), flags=cv2.INTER_LINEAR)
        inside = float(placed.sum())
        if inside < 4:
            return 0.0
        explained = float((placed * evidence).sum())
        centre = W[:, :2] @ (ref.centre * ref.scale) + W[:, 2]
        radius = 1.3 * ref.half_length * ref.scale * np.sqrt(abs(np.linalg.det(W[:, :2])))
        yy, xx = np.ogrid[:h, :w]
        near = ((xx - centre[0]) ** 2 + (yy - centre[1]) ** 2) <= radius ** 2
        care = cv2.warpAffine(ref.care, W.astype(np.float64), (w, h), flags=cv2.INTER_NEAREST, borderValue=1.0)
        nearby = float((evidence * care)[near].sum())
        precision = explained / inside
        recall = explained / max(nearby, 1e-6)
        return 0.0 if precision + recall <= 0 else 2 * precision * recall / (precision + recall)

    def _coarse(self, ref: _Reference, evidence: np.ndarray) -> tuple[np.ndarray, float, float] | None:
        """Blob centre (coarse px), axis (radians) and elongation of the strongest object-sized blob."""
        cfg = self.config
        k = cfg.prior_scale / cfg.coarse_step
        size = max(3, int(round(np.sqrt(ref.area) * k)) | 1)
        smooth = cv2.boxFilter(evidence, -1, (size, size))
        _, peak, _, (px, py) = cv2.minMaxLoc(smooth)
        if peak <= 1e-3:
            return None
        h, w = evidence.shape
        yy, xx = np.mgrid[:h, :w].astype(np.float32)
        radius = max(1.2 * ref.half_length * k, 2.0)
        cx, cy = float(px), float(py)
        for _ in range(4):
            near = ((xx - cx) ** 2 + (yy - cy) ** 2) <= radius ** 2
            wgt = evidence * near
            total = float(wgt.sum())
            if total <= 1e-6:
                return None
            cx, cy = float((wgt * xx).sum() / total), float((wgt * yy).sum() / total)
        mu20 = float((wgt * (xx - cx) ** 2).sum() / total)
        mu02 = float((wgt * (yy - cy) ** 2).sum() / total)
        mu11 = float((wgt * (xx - cx) * (yy - cy)).sum() / total)
        return np.array([cx, cy]), 0.5 * np.arctan2(2 * mu11, mu20 - mu02), total

    def _turns(self, ref: _Reference, axis: float) -> list[float]:
        if ref.elongated:
            base = axis - ref.axis
            return [base, base + np.pi]
        n = self.config.round_turns
        return [axis - ref.axis + 2 * np.pi * i / n for i in range(n)]

    def _pose(self, ref: _Reference, W: np.ndarray, origin: tuple[int, int], score: float) -> TaglessPose:
        H = self._frame_homography(W, ref, origin)
        mapped = H @ np.array([ref.tag_centre[0], ref.tag_centre[1], 1.0])
        rotation = object_rotation(H, ref.tag_centre, mapped[:2] / mapped[2], "corrected")
        return TaglessPose(ref.tag_id, H, float(rotation), float(score))

    @staticmethod
    def _angle(W: np.ndarray) -> float:
        return float(np.arctan2(W[1, 0], W[0, 0]))

    def _search_object(self, ref: _Reference, fine: np.ndarray, lab: np.ndarray,
                       found) -> list[tuple[float, np.ndarray]]:
        """Every aligned start of one object: (score, window affine), best first."""
        centre, axis, _ = found
        cfg = self.config
        centre_fine = (centre + 0.5) * cfg.coarse_step / cfg.fine_step - 0.5
        out = []
        for theta in self._turns(ref, axis):
            W = self._align(ref, fine, self._initial(ref, centre_fine, theta))
            out.append((self._score(ref, fine, W, lab), W))
        out.sort(key=lambda item: -item[0])
        return out

    # ------------------------------------------------------------------ public
    def _searched(self, frame: np.ndarray) -> tuple[tuple[int, int, int, int], np.ndarray] | TaglessMiss:
        """The search window's bounds and a contiguous copy of it, or the frame-too-small miss."""
        try:
            x0, y0, x1, y1 = self._window(frame)
        except ValueError as exc:
            return TaglessMiss(FRAME_TOO_SMALL, str(exc))
        return (x0, y0, x1, y1), np.ascontiguousarray(frame[y0:y1, x0:x1])

    def search_window(self, frame: np.ndarray) -> np.ndarray:
        """The part of ``frame`` searched (the ROI and ``search_margin`` round it): what a
        background (:func:`~handoverlib.frames.background.median_background`) is made of.

        Raises
        ------
        ValueError
            The frame is too small for the ROI.
        """
        x0, y0, x1, y1 = self._window(frame)
        return frame[y0:y1, x0:x1]

    def locate(self, frame: np.ndarray, previous: TaglessPose | None = None, background: np.ndarray | None = None,
               skins: Sequence[SkinRange] = (SkinRange(),), occluded: np.ndarray | None = None
               ) -> TaglessPose | TaglessMiss:
        """The object held in the ROI of one unmirrored BGR frame, or why there is none.

        Parameters
        ----------
        frame : ndarray
            BGR ``uint8`` frame, unmirrored (flipped), px.
        previous : TaglessPose, optional
            The previous frame's pose in the same session: its object is aligned from it first
            (tracking); a poor fit falls back to a full search. The ``"segment"`` method tracks
            only with a ``background``: a single shot is searched whole.
        background : ndarray, optional
            ``"segment"``: the recording's background over the search window
            (:meth:`search_window` of its frames, their
            :func:`~handoverlib.frames.background.median_background`). Without it (a single
            shot) the room is estimated from the window itself
            (:func:`~handoverlib.frames.background.room_background`).
        skins : sequence of SkinRange
            ``"segment"``: the hands' colour ranges (a pixel in any is a hand's; default the
            thesis's fixed range; none where no hand is in the picture).
        occluded : ndarray of bool, optional
            ``"segment"``: frame pixels known to hide the object (a label painted over),
            treated as a hand over it: neither for nor against a pose.

        Returns
        -------
        TaglessPose or TaglessMiss

        Raises
        ------
        ValueError
            ``background`` is not the size of the frame's search window, or ``occluded`` not
            the frame's size.
        """
        if self.config.method == "template":
            return self._locate_template(frame, previous)
        if self.config.method == "segment":
            return self._locate_segment(frame, previous, background, skins, occluded)
        return self._locate_colour(frame, previous)

    # ------------------------------------------------------------------ segment method
    def _locate_segment(self, frame: np.ndarray, previous: TaglessPose | None, background: np.ndarray | None,
                        skins: Sequence[SkinRange], occluded: np.ndarray | None) -> TaglessPose | TaglessMiss:
        cfg = self.config
        found = self._searched(frame)
        if isinstance(found, TaglessMiss):
            return found
        (x0, y0, x1, y1), window = found
        hidden = None
        if occluded is not None:
            if occluded.shape != frame.shape[:2]:
                raise ValueError(f"occluded {occluded.shape} is not the frame's size {frame.shape[:2]}")
            hidden = np.asarray(occluded[y0:y1, x0:x1], bool)
        if background is None:
            return self._locate_single_shot(window, (x0, y0), skins, hidden)
        view = _SegmentView.of(self._foreground(window, background, skins, hidden), (x0, y0), cfg)
        if view is None:
            return TaglessMiss(NO_OBJECT_FOUND, "nothing but the room, hands and arms stands out in the search window")
        if previous is not None and previous.tag_id in self.templates:
            tpl = self.templates[previous.tag_id]
            start = self._template_from_pose(tpl, previous)
            # the object's distance from the camera hardly changes from one frame to the next, and
            # a thin tool with a hand over one end holds its scale poorly: a track's scale moves
            # by TRACK_SCALE_STEP at most
            lo, hi = cfg.segment_scales
            kept = (max(lo, start.scale / (1 + TRACK_SCALE_STEP)), min(hi, start.scale * (1 + TRACK_SCALE_STEP)))
            tracked = self._segment_refine(tpl, start, view, kept)
            if tracked.score >= cfg.segment_track_score:
                return self._tracked_pose(tpl, tracked, view, kept)
        return self._segment_decision(view, self._segment_search(view, SEGMENT_SHIFTS))

    def _tracked_pose(self, tpl: _Template, tracked: _Candidate, view: _SegmentView,
                      scales: tuple[float, float]) -> TaglessPose:
        """The pose of a track refined from the previous frame's: an end does not flip from one
        frame to the next, so only a clearly better half turn overrides it (hands over both ends
        hide what tells them apart); a symmetric object's upright turn."""
        if tpl.symmetric:
            return self._upright_pose(tpl, tracked)
        turned = self._segment_refine(tpl, _turned(tracked), view, scales)
        return self._template_pose(tpl, turned if turned.score > tracked.score + self.config.segment_turn_margin
                                   else tracked)

    def _foreground(self, window: np.ndarray, background: np.ndarray, skins: Sequence[SkinRange],
                    hidden: np.ndarray | None, grow: bool = True) -> ForegroundParts:
        """:func:`~handoverlib.frames.background.foreground_parts` with this locator's settings,
        grown down to ``segment_grow_threshold`` where ``grow``, the ``hidden`` pixels (window px)
        counted as a hand's."""
        cfg = self.config
        parts = foreground_parts(window, background, skins, threshold=cfg.segment_threshold,
                                 border=cfg.segment_border, min_area=cfg.segment_min_area,
                                 lightness=cfg.template_lightness, shadow_chroma=cfg.segment_shadow_chroma,
                                 grow_threshold=cfg.segment_grow_threshold if grow else None)
        if hidden is None:
            return parts
        return replace(parts, skin=parts.skin | hidden, object=parts.object & ~hidden)

    def _locate_single_shot(self, window: np.ndarray, origin: tuple[int, int], skins: Sequence[SkinRange],
                            hidden: np.ndarray | None) -> TaglessPose | TaglessMiss:
        """The segment method on a shot with no background: what stands out of the room
        estimated from the shot (:func:`~handoverlib.frames.background.room_background`), in
        each of its ``SHOT_GROUPS`` largest groups (the room's texture and edges, or other things
        lying about, stand out too); the group whose best pose scores most decides."""
        cfg = self.config
        largest = max(np.count_nonzero(t.silhouette) for t in self.templates.values()) * cfg.segment_scales[1] ** 2
        # a room estimated from the shot itself is too rough to grow the foreground into
        parts = self._foreground(window, room_background(window, largest), skins, hidden, grow=False)
        reach = max(t.half_length for t in self.templates.values()) * cfg.segment_scales[1]
        groups = largest_groups(parts.object, max(1, int(round(SHOT_LINK * reach))), SHOT_GROUPS, parts.skin)
        views = [v for v in (_SegmentView.of(replace(parts, object=g), origin, cfg) for g in groups) if v is not None]
        if not views:
            return TaglessMiss(NO_OBJECT_FOUND, "nothing but the room stands out in the search window")
        # no track to start from, and the mask's axis is not the object's where a part of it is
        # hidden or looks like the room: every object is started at SHOT_TURNS turns
        searched = [(view, self._segment_search(view, SHOT_SHIFTS, SHOT_TURNS)) for view in views]
        view, refined = max(searched, key=lambda vr: vr[1][0].score if vr[1] else 0.0)
        return self._segment_decision(view, refined)

    def _segment_search(self, view: _SegmentView, shifts: tuple[float, ...], turns: int | None = None
                        ) -> list[_Candidate]:
        """Every start (:meth:`_segment_starts`) refined, and the best moved along its own axis by
        ``POLISH_SHIFTS`` and refined again, the best first: the starts are a quarter of a half
        length apart, and a thin tool's refinement stops where its wide part meets a hand. Only
        the best is polished (for speed): a rival object must beat a polished pose to make the
        frame ambiguous."""
        refined = sorted((self._segment_refine(self.templates[c.tag_id], c, view)
                          for c in self._segment_starts(view, shifts, turns)), key=lambda c: -c.score)
        if not refined:
            return refined
        best = refined[0]
        tpl = self.templates[best.tag_id]
        along = self._half_axis(best.tag_id, best.theta, best.scale)
        polished = [self._segment_refine(tpl, _Candidate(best.tag_id, float(best.x + shift * along[0]),
                                                         float(best.y + shift * along[1]), best.theta, best.scale),
                                         view) for shift in POLISH_SHIFTS]
        return sorted(refined + polished, key=lambda c: -c.score)

    def _segment_decision(self, view: _SegmentView, refined: list[_Candidate]) -> TaglessPose | TaglessMiss:
        """The pose of the best refined candidate, or why there is none: too low a score, a rival
        object or its own half turn too close (a symmetric object given its upright turn)."""
        cfg = self.config
        if not refined or refined[0].score < cfg.segment_min_score:
            score = refined[0].score if refined else 0.0
            return TaglessMiss(NO_OBJECT_FOUND, f"best score {score:.3f} < {cfg.segment_min_score}")
        best = refined[0]
        rival = next((c for c in refined[1:] if c.tag_id != best.tag_id), None)
        if rival is not None and rival.score >= best.score - cfg.segment_object_margin:
            return TaglessMiss(AMBIGUOUS_POSE, f"object {best.tag_id} ({best.score:.3f}) or {rival.tag_id} "
                                               f"({rival.score:.3f})")
        tpl = self.templates[best.tag_id]
        if tpl.symmetric:
            return self._upright_pose(tpl, best)
        turned = self._segment_refine(tpl, _turned(best), view)
        if turned.score > best.score:           # refined from the other end, it found the better pose
            best, turned = turned, best
        if turned.score >= best.score - cfg.segment_turn_margin:
            return TaglessMiss(AMBIGUOUS_POSE, f"object {best.tag_id}: its half turn scores {turned.score:.3f} "
                                               f"against {best.score:.3f}")
        return self._template_pose(tpl, best)

    def _upright_pose(self, tpl: _Template, cand: _Candidate) -> TaglessPose:
        """A half-turn symmetric object's pose: of the two that look the same, the one turned
        less from its reference (a rotation within +-90 deg)."""
        pose = self._template_pose(tpl, cand)
        if abs(pose.rotation) <= np.pi / 2:
            return pose
        turned = self._template_pose(tpl, _turned(cand))
        return TaglessPose(turned.tag_id, turned.homography, turned.rotation, pose.score)

    def _half_turn_symmetric(self, tpl: _Template, image: np.ndarray) -> bool:
        """Whether the reference scores as well turned by a half turn as in place, on its own
        photograph on its black background (within 0.95 of it)."""
        mask = tpl.silhouette > 0
        none = np.zeros_like(mask)
        lightness = self.config.template_lightness
        parts = ForegroundParts(mask, none, none, mask, blurred_lab(image, lightness),
                                blurred_lab(np.zeros_like(image), lightness))
        view = _SegmentView.of(parts, (0, 0), replace(self.config, segment_min_opacity=1.0))
        if view is None:
            return False
        in_place = _Candidate(tpl.tag_id, float(tpl.centre[0]), float(tpl.centre[1]), 0.0, 1.0)
        own = self._segment_score(tpl, in_place, view)
        return own > 0 and self._segment_score(tpl, _turned(in_place), view) >= 0.95 * own

    def _segment_starts(self, view: _SegmentView, shifts: tuple[float, ...] = SEGMENT_SHIFTS,
                        turns: int | None = None) -> list[_Candidate]:
        """Starting poses: every object on the mask's axis (both ends, or ``round_turns`` turns of
        a round object or in a round mask; with ``turns``, that many of any), its centroid at the
        mask's or moved along its own axis by ``shifts``, the best two of each; of those, the
        ``segment_objects`` objects' whose best scores most."""
        cfg = self.config
        scale = float(np.mean(cfg.segment_scales))
        per_object = []
        for tag_id, tpl in self.templates.items():
            ref = self.references[tag_id]
            # the mask's axis is the object's only where the mask is elongated too (not a
            # scissors' rings, the rest of it hidden or the room's colour)
            n = turns or (2 if ref.elongated and view.elongated else cfg.round_turns)
            own = []
            for turn in (2 * np.pi * i / n for i in range(n)):
                theta = view.axis - ref.axis + turn
                # what a hand, or the room's colour, hides of one end moves the mask's centroid
                # along the object's axis
                along = self._half_axis(tag_id, theta, scale)
                for shift in shifts:
                    x, y = view.centroid + shift * along
                    cand = _Candidate(tag_id, float(x), float(y), theta, scale)
                    cand.score = self._segment_score(tpl, cand, view)
                    own.append(cand)
            per_object.append(sorted(own, key=lambda c: -c.score)[:2])
        per_object.sort(key=lambda own: -own[0].score)
        return [cand for own in per_object[:cfg.segment_objects] for cand in own]

    def _half_axis(self, tag_id: int, theta: float, scale: float) -> np.ndarray:
        """Frame px from an object's centre to the end of its axis, at a pose's turn and scale."""
        axis = theta + self.references[tag_id].axis
        return self.templates[tag_id].half_length * scale * np.array([np.cos(axis), np.sin(axis)])

    def _segment_score(self, tpl: _Template, cand: _Candidate, view: _SegmentView) -> float:
        """sqrt(colour precision x coverage), 0-1: the silhouette's points that land on the
        object's mask in the reference's colour, or in it blended with the room (glass; a hand
        over a point, or a part the room's colour, counts neither for nor against the pose), and
        the share of the mask the silhouette covers."""
        cfg = self.config
        k = -0.5 / cfg.segment_tolerance ** 2
        c, s = np.cos(cand.theta) * cand.scale, np.sin(cand.theta) * cand.scale
        R = np.array([[c, -s], [s, c]], np.float32)
        shift = np.array([cand.x, cand.y], np.float32) - view.origin
        p = tpl.inside @ R.T + shift
        seen = cv2.remap(view.features, p[:, 0].reshape(-1, 1), p[:, 1].reshape(-1, 1), cv2.INTER_LINEAR,
                         borderMode=cv2.BORDER_CONSTANT, borderValue=0).reshape(len(p), -1)
        lab, mask, hands, room = seen[:, :3], seen[:, 3], seen[:, 4], seen[:, 5:8]
        if cfg.segment_colour_shift > 0:
            # another light than the reference's: its shift of each channel, fitted on the mask
            on = (mask > 0.5) & (hands < 0.5)
            if on.any():
                lab = lab - np.clip(np.median(lab[on] - tpl.inside_lab[on], axis=0),
                                    -cfg.segment_colour_shift, cfg.segment_colour_shift)
        d = lab - tpl.inside_lab
        agree = np.exp(k * np.einsum("ij,ij->i", d, d))
        towards = tpl.inside_lab - room
        reach = np.einsum("ij,ij->i", towards, towards)
        if cfg.segment_min_opacity < 1:
            # see-through (glass): the frame shows the object blended with the room behind it
            in_room = lab - room
            opacity = min(max(float(np.einsum("ij,ij->", in_room, towards)) / max(float(reach.sum()), 1e-6),
                              cfg.segment_min_opacity), 1.0)
            d = in_room - opacity * towards
            agree = np.maximum(agree, np.exp(k * np.einsum("ij,ij->i", d, d)))
        # a hand over a point: don't care, unless it has the object's colour; a part that looks like
        # the room behind it (a steel blade, a ring's hole) cannot be seen
        care = (1.0 - hands * (1.0 - agree)) * (reach > cfg.segment_threshold ** 2)
        precision = float(np.dot(agree * np.maximum(mask, hands), care)) / max(float(care.sum()), 1.0)
        back = (view.points - shift) @ (R / cand.scale ** 2) + tpl.centre.astype(np.float32)   # inverse similarity
        shape = tpl.silhouette if tpl.cover is None else tpl.cover
        covered = cv2.remap(shape, back[:, 0].reshape(-1, 1), back[:, 1].reshape(-1, 1), cv2.INTER_NEAREST,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
        return float(np.sqrt(max(precision, 0.0) * np.count_nonzero(covered) / len(back)))

    def _segment_refine(self, tpl: _Template, cand: _Candidate, view: _SegmentView,
                        scales: tuple[float, float] | None = None) -> _Candidate:
        """Pattern search over position, rotation and scale (steps halved down to 0.25 px, 0.25 deg),
        the scale kept within ``scales`` (default ``segment_scales``)."""
        lo, hi = scales or self.config.segment_scales
        start = _Candidate(cand.tag_id, cand.x, cand.y, cand.theta, float(np.clip(cand.scale, lo, hi)))
        return _pattern_search(start, lambda c: self._segment_score(tpl, c, view), (lo, hi),
                               {"x": 4.0, "y": 4.0, "theta": np.radians(6.0), "scale": 0.05}, 80)

    def _locate_colour(self, frame: np.ndarray, previous: TaglessPose | None) -> TaglessPose | TaglessMiss:
        cfg = self.config
        found = self._searched(frame)
        if isinstance(found, TaglessMiss):
            return found
        (x0, y0, x1, y1), window = found
        origin = (x0, y0)
        fine_img = cv2.resize(window, ((x1 - x0) // cfg.fine_step, (y1 - y0) // cfg.fine_step),
                              interpolation=cv2.INTER_AREA)
        fine_index = _lab_index(fine_img, cfg.colour_bins)
        fine_lab = cv2.cvtColor(fine_img, cv2.COLOR_BGR2LAB).astype(np.float32)
        coarse_index = _lab_index(cv2.resize(window, ((x1 - x0) // cfg.coarse_step, (y1 - y0) // cfg.coarse_step),
                                             interpolation=cv2.INTER_AREA), cfg.colour_bins)
        fine_cache: dict[int, np.ndarray] = {}

        def fine_evidence(tag_id: int) -> np.ndarray:
            if tag_id not in fine_cache:
                fine_cache[tag_id] = cv2.GaussianBlur(self._evidence(fine_index, self.references[tag_id],
                                                                     cfg.fine_step), (3, 3), 0)
            return fine_cache[tag_id]

        if previous is not None and previous.tag_id in self.references:
            ref = self.references[previous.tag_id]
            evidence = fine_evidence(ref.tag_id)
            W = self._align(ref, evidence, self._window_affine(previous.homography, ref, origin).astype(np.float32))
            score = self._score(ref, evidence, W, fine_lab)
            if score >= cfg.track_min_score:
                return self._pose(ref, W, origin, score)

        ranked = []
        for tag_id, ref in self.references.items():
            evidence = self._evidence(coarse_index, ref, cfg.coarse_step)
            found = self._coarse(ref, evidence)
            if found is None:
                continue
            expected = ref.area * (cfg.prior_scale / cfg.coarse_step) ** 2
            ranked.append((min(found[2] / expected, 1.0 / max(found[2] / expected, 1e-6)), tag_id, found, evidence))
        if not ranked:
            return TaglessMiss(NO_OBJECT_FOUND, "no colour of a known object in the ROI")
        ranked.sort(key=lambda item: -item[0])
        best: tuple[float, int, list] | None = None
        for _, tag_id, found, coarse_evidence in ranked[:cfg.candidates]:
            ref = self.references[tag_id]
            aligned = self._search_object(ref, fine_evidence(tag_id), fine_lab, found)
            if aligned and (best is None or aligned[0][0] > best[0]):
                best = (aligned[0][0], tag_id, aligned)
        if best is None or best[0] < cfg.min_score:
            score = 0.0 if best is None else best[0]
            return TaglessMiss(NO_OBJECT_FOUND, f"best score {score:.3f} < {cfg.min_score}")
        score, tag_id, aligned = best
        ref = self.references[tag_id]
        W = aligned[0][1]
        rivals = list(aligned[1:])
        if ref.elongated or len(rivals) == 0:
            flipped = self._initial(ref, W[:, :2] @ (ref.centre * ref.scale) + W[:, 2], self._angle(W) + np.pi)
            Wf = self._align(ref, fine_evidence(tag_id), flipped)
            rivals.append((self._score(ref, fine_evidence(tag_id), Wf, fine_lab), Wf))
        for rival_score, Wr in rivals:
            turn = abs((np.degrees(self._angle(Wr) - self._angle(W)) + 180) % 360 - 180)
            if turn > cfg.ambiguity_degrees and rival_score >= score - cfg.ambiguity_margin:
                return TaglessMiss(AMBIGUOUS_POSE, f"object {tag_id}: a pose turned {turn:.0f} deg scores "
                                                   f"{rival_score:.3f} against {score:.3f}")
        return self._pose(ref, W, origin, score)

    # ------------------------------------------------------------------ template method
    def _prepare_template(self, tag_id: int, obj: ReferenceObject, given: np.ndarray | None) -> _Template | None:
        cfg = self.config
        binary = np.where(obj.mask > 127, 255, 0).astype(np.uint8)
        label = label_region(binary.shape, obj.tag_corners)
        if given is not None:
            silhouette = np.where(np.asarray(given) > 127, 255, 0).astype(np.uint8)
        else:
            silhouette = untagged_silhouette(binary, obj.tag_corners)
        care = ((silhouette > 0) & (label == 0) & (binary > 0)).astype(np.uint8)
        # the object's soft rim (anti-aliased edge, blur) is left out of the colour comparison
        care = cv2.erode(care, np.ones((3, 3), np.uint8))
        if care.sum() < 20:
            return None
        m = cv2.moments(silhouette, binaryImage=True)
        centre = np.array([m["m10"] / m["m00"], m["m01"] / m["m00"]])
        ys, xs = np.nonzero(silhouette)
        half_length = float(np.sqrt(((xs - centre[0]) ** 2 + (ys - centre[1]) ** 2).max()))
        feat = weighted_lab(obj.image, cfg.template_lightness)
        prior = float(np.mean(cfg.template_scales))
        # sample points: a grid of about 1.5 frame px at the prior scale
        spacing = max(1, int(round(1.5 / prior)))
        grid = np.zeros_like(care)
        grid[::spacing, ::spacing] = 1
        py, px = np.nonzero(care & grid)
        inside = np.column_stack([px, py]).astype(np.float32) - centre.astype(np.float32)
        inside_lab = feat[py, px]
        ring_out = max(2, int(round(cfg.template_ring / prior)))
        ring_in = max(1, int(round(1.5 / prior)))
        outer = cv2.dilate(silhouette, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * ring_out + 1,) * 2))
        inner = cv2.dilate(silhouette, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * ring_in + 1,) * 2))
        band = (outer > 0) & (inner == 0) & (grid > 0)
        ry, rx = np.nonzero(band)
        sigma = 2.0 * ring_out
        weight = cv2.GaussianBlur(care.astype(np.float32), (0, 0), sigma)
        spread = cv2.GaussianBlur(feat * care[..., None], (0, 0), sigma) / np.maximum(weight, 1e-6)[..., None]
        ring = np.column_stack([rx, ry]).astype(np.float32) - centre.astype(np.float32)
        ring_lab = spread[ry, rx]
        # coarse pyramid: the reference turned and scaled about its centroid, at 1 / coarse_step
        step = cfg.coarse_step
        blurred = cv2.GaussianBlur(feat, (0, 0), 0.5 * step / prior)
        care_f = care.astype(np.float32)
        coarse = []
        for s in (cfg.template_scales if cfg.method == "template" else ()):
            k = s / step
            radius = int(np.ceil(half_length * k)) + 2
            size = (2 * radius + 1, 2 * radius + 1)
            for theta in np.radians(np.arange(0.0, 360.0, cfg.template_step_deg)):
                c, sn = np.cos(theta), np.sin(theta)
                A = np.array([[k * c, -k * sn, 0.0], [k * sn, k * c, 0.0]])
                A[:, 2] = radius - A[:, :2] @ centre
                T = cv2.warpAffine(blurred, A, size, flags=cv2.INTER_LINEAR)
                M = (cv2.warpAffine(care_f, A, size, flags=cv2.INTER_LINEAR) > 0.99).astype(np.float32)
                if M.sum() < 3:
                    M = (cv2.warpAffine(care_f, A, size, flags=cv2.INTER_LINEAR) > 0.3).astype(np.float32)
                coarse.append((float(s), float(theta), T, M, float(radius)))
        return _Template(tag_id, centre, np.asarray(obj.tag_centre, np.float64), half_length, inside,
                         inside_lab.astype(np.float32), ring, ring_lab.astype(np.float32), tuple(coarse), silhouette)

    def _template_score(self, tpl: _Template, cand: _Candidate, image: np.ndarray, origin) -> float:
        """Robust masked agreement of a pose with the window's weighted Lab ``image`` (full res)."""
        cfg = self.config
        c, s = np.cos(cand.theta) * cand.scale, np.sin(cand.theta) * cand.scale
        R = np.array([[c, -s], [s, c]], np.float32)
        shift = np.array([cand.x - origin[0], cand.y - origin[1]], np.float32)
        k = -0.5 / cfg.template_tolerance ** 2

        def sample(points):
            p = points @ R.T + shift
            return cv2.remap(image, p[:, 0].reshape(-1, 1), p[:, 1].reshape(-1, 1), cv2.INTER_LINEAR,
                             borderMode=cv2.BORDER_REPLICATE).reshape(-1, 3)

        d = sample(tpl.inside) - tpl.inside_lab
        agree = float(np.exp(k * (d * d).sum(axis=1)).mean())
        d = sample(tpl.ring) - tpl.ring_lab
        contrast = float(1.0 - np.exp(k * (d * d).sum(axis=1)).mean()) if len(d) else 1.0
        return float(agree ** (1 - cfg.template_contrast) * max(contrast, 0.0) ** cfg.template_contrast)

    def _template_refine(self, tpl: _Template, cand: _Candidate, image: np.ndarray, origin) -> _Candidate:
        """Pattern search over position, rotation and scale (steps halved down to 0.25 px, 0.25 deg)."""
        scales = (0.8 * min(self.config.template_scales), 1.2 * max(self.config.template_scales))
        return _pattern_search(_Candidate(cand.tag_id, cand.x, cand.y, cand.theta, cand.scale),
                               lambda c: self._template_score(tpl, c, image, origin), scales,
                               {"x": 2.0, "y": 2.0, "theta": np.radians(3.0), "scale": 0.03}, 60)

    def _template_coarse(self, tpl: _Template, small: np.ndarray, pad: int, origin, box, *,
                         near: _Candidate | None = None) -> list[_Candidate]:
        """Best place of every coarse template (those near ``near``'s turn and scale) whose centroid
        lies in ``box`` (x0, y0, x1, y1 frame px), in the padded small window."""
        cfg = self.config
        step = cfg.coarse_step
        out = []
        to_small = lambda v, o: (v - o - 0.5 * (step - 1)) / step + pad      # noqa: E731
        bx0, by0 = to_small(box[0], origin[0]), to_small(box[1], origin[1])
        bx1, by1 = to_small(box[2], origin[0]), to_small(box[3], origin[1])
        for s, theta, T, M, radius in tpl.coarse:
            if near is not None:
                if _turn_degrees(theta, near.theta) > cfg.template_track_deg + cfg.template_step_deg / 2:
                    continue
                if len(cfg.template_scales) > 1 and abs(np.log(s / near.scale)) > 0.12:
                    continue
            x0, y0 = int(max(np.floor(bx0 - radius), 0)), int(max(np.floor(by0 - radius), 0))
            x1 = int(min(np.ceil(bx1 + radius) + 1, small.shape[1]))
            y1 = int(min(np.ceil(by1 + radius) + 1, small.shape[0]))
            region = small[y0:y1, x0:x1]
            if region.shape[0] < T.shape[0] or region.shape[1] < T.shape[1]:
                continue
            result = cv2.matchTemplate(region, T, cv2.TM_SQDIFF, mask=M)
            _, _, (lx, ly), _ = cv2.minMaxLoc(result)
            ux, uy = lx + x0 + radius - pad, ly + y0 + radius - pad
            out.append(_Candidate(tpl.tag_id, origin[0] + step * ux + 0.5 * (step - 1),
                                  origin[1] + step * uy + 0.5 * (step - 1), theta, s))
        return out

    def _template_pose(self, tpl: _Template, cand: _Candidate) -> TaglessPose:
        c, s = np.cos(cand.theta) * cand.scale, np.sin(cand.theta) * cand.scale
        R = np.array([[c, -s], [s, c]])
        H = np.eye(3)
        H[:2, :2] = R
        H[:2, 2] = np.array([cand.x, cand.y]) - R @ tpl.centre
        mapped = H @ np.array([tpl.tag_centre[0], tpl.tag_centre[1], 1.0])
        rotation = object_rotation(H, tpl.tag_centre, mapped[:2] / mapped[2], "corrected")
        return TaglessPose(tpl.tag_id, H, float(rotation), float(cand.score))

    def _template_from_pose(self, tpl: _Template, pose: TaglessPose) -> _Candidate:
        H = np.asarray(pose.homography, np.float64)
        H = H / H[2, 2]
        at = H @ np.array([tpl.centre[0], tpl.centre[1], 1.0])
        return _Candidate(tpl.tag_id, float(at[0] / at[2]), float(at[1] / at[2]), float(np.arctan2(H[1, 0], H[0, 0])),
                          float(np.sqrt(abs(np.linalg.det(H[:2, :2])))))

    def _locate_template(self, frame: np.ndarray, previous: TaglessPose | None) -> TaglessPose | TaglessMiss:
        cfg = self.config
        try:
            x0, y0, x1, y1 = self._window(frame)
        except ValueError as exc:
            return TaglessMiss(FRAME_TOO_SMALL, str(exc))
        if not self.templates:
            return TaglessMiss(NO_OBJECT_FOUND, "no reference object with a usable template")
        window = np.ascontiguousarray(frame[y0:y1, x0:x1])
        origin = (x0, y0)
        image = cv2.GaussianBlur(weighted_lab(window, cfg.template_lightness), (0, 0), 1.0)
        step = cfg.coarse_step
        small = weighted_lab(cv2.resize(window, ((x1 - x0) // step, (y1 - y0) // step), interpolation=cv2.INTER_AREA),
                              cfg.template_lightness)
        pad = max(int(max(c[4] for c in t.coarse)) for t in self.templates.values())
        small = cv2.copyMakeBorder(small, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=(-500.0, -500.0, -500.0))

        if previous is not None and previous.tag_id in self.templates:
            tpl = self.templates[previous.tag_id]
            last = self._template_from_pose(tpl, previous)
            reach = cfg.template_track_px
            starts = [last] + self._template_coarse(tpl, small, pad, origin, (last.x - reach, last.y - reach,
                                                                               last.x + reach, last.y + reach), near=last)
            for cand in starts:
                cand.score = self._template_score(tpl, cand, image, origin)
            starts.sort(key=lambda c: -c.score)
            best = max((self._template_refine(tpl, c, image, origin) for c in starts[:2]), key=lambda c: c.score)
            if best.score >= cfg.template_track_score:
                turned = self._template_refine(tpl, _Candidate(best.tag_id, best.x, best.y, best.theta + np.pi,
                                                               best.scale), image, origin)
                if turned.score < best.score - cfg.template_turn_margin:
                    return self._template_pose(tpl, best)

        ids = list(self.templates)
        if cfg.template_objects < len(ids):
            ids = self._colour_ranking(window)[:cfg.template_objects] or ids
        # coarse poses are off by up to half a coarse step and rotation step: ranked on a blurred image
        rough = cv2.GaussianBlur(image, (0, 0), 0.6 * step)
        rx0, ry0, rx1, ry1 = self.roi.bounds(frame.shape)
        found: list[_Candidate] = []
        for tag_id in ids:
            tpl = self.templates[tag_id]
            # the object's centroid lies within its tag place's distance of the ROI (where its tag place is)
            reach = float(np.hypot(*(tpl.tag_centre - tpl.centre))) * max(cfg.template_scales) * 1.2 + 2 * step
            for cand in self._template_coarse(tpl, small, pad, origin, (rx0 - reach, ry0 - reach, rx1 + reach, ry1 + reach)):
                cand.score = self._template_score(tpl, cand, rough, origin)
                found.append(cand)
        found.sort(key=lambda c: -c.score)
        kept: list[_Candidate] = []
        per_object: dict[int, int] = {}
        for cand in found:                      # the best few, at most two per object
            if per_object.get(cand.tag_id, 0) < 2 and all(
                    _template_distinct(cand, k, cfg.ambiguity_degrees, 20.0) for k in kept):
                kept.append(cand)
                per_object[cand.tag_id] = per_object.get(cand.tag_id, 0) + 1
            if len(kept) >= cfg.template_candidates:
                break
        if not kept:
            return TaglessMiss(NO_OBJECT_FOUND, "no template fits in the search window")
        refined = sorted((self._template_refine(self.templates[c.tag_id], c, image, origin) for c in kept),
                         key=lambda c: -c.score)
        best = refined[0]
        if best.score < cfg.template_min_score:
            return TaglessMiss(NO_OBJECT_FOUND, f"best score {best.score:.3f} < {cfg.template_min_score}")
        tpl = self.templates[best.tag_id]
        flipped = _Candidate(best.tag_id, best.x, best.y, best.theta + np.pi, best.scale)
        rivals = refined[1:] + [self._template_refine(tpl, flipped, image, origin)]
        for rival in rivals:
            if rival.score < best.score - max(cfg.template_margin, cfg.template_turn_margin):
                continue
            if rival.tag_id != best.tag_id:
                if rival.score < best.score - cfg.template_margin:
                    continue
                if np.hypot(rival.x - best.x, rival.y - best.y) < tpl.half_length * best.scale:
                    return TaglessMiss(AMBIGUOUS_POSE, f"object {best.tag_id} ({best.score:.3f}) or {rival.tag_id} "
                                                       f"({rival.score:.3f})")
            elif _turn_degrees(rival.theta, best.theta) > cfg.ambiguity_degrees:
                return TaglessMiss(AMBIGUOUS_POSE, f"object {best.tag_id}: a pose turned "
                                                   f"{_turn_degrees(rival.theta, best.theta):.0f} deg scores "
                                                   f"{rival.score:.3f} against {best.score:.3f}")
        return self._template_pose(tpl, best)

    def _colour_ranking(self, window: np.ndarray) -> list[int]:
        """Object ids by colour evidence in the window (the ``"colour"`` method's stage 1-2), best first."""
        cfg = self.config
        h, w = window.shape[:2]
        index = _lab_index(cv2.resize(window, (w // cfg.coarse_step, h // cfg.coarse_step), interpolation=cv2.INTER_AREA),
                           cfg.colour_bins)
        ranked = []
        for tag_id in self.templates:
            ref = self.references[tag_id]
            found = self._coarse(ref, self._evidence(index, ref, cfg.coarse_step))
            if found is None:
                continue
            expected = ref.area * (cfg.prior_scale / cfg.coarse_step) ** 2
            ranked.append((min(found[2] / expected, 1.0 / max(found[2] / expected, 1e-6)), tag_id))
        ranked.sort(key=lambda item: -item[0])
        return [t for _, t in ranked]


# ---------------------------------------------------------------------------- template method
@dataclass(frozen=True)
class _Template:
    """One reference object for the ``"template"`` method (reference px about ``centre``)."""

    tag_id: int
    centre: np.ndarray            # untagged silhouette centroid, reference px
    tag_centre: np.ndarray
    half_length: float            # largest centroid -> silhouette distance, reference px
    inside: np.ndarray = field(repr=False)        # (N, 2) float32 sample points (no label), about centre
    inside_lab: np.ndarray = field(repr=False)    # (N, 3) float32 weighted Lab at them
    ring: np.ndarray = field(repr=False)          # (M, 2) float32 points just outside the silhouette
    ring_lab: np.ndarray = field(repr=False)      # (M, 3) the object's colour nearest them
    coarse: tuple = field(repr=False)             # [(scale, theta, template, mask, offset)] at coarse_step
    silhouette: np.ndarray = field(repr=False, default=None)   # uint8 untagged silhouette, reference px
    symmetric: bool = False       # the reference looks the same turned by a half turn (segment method)
    cover: np.ndarray = field(repr=False, default=None)       # silhouette grown by the rim (segment method)


@dataclass
class _Candidate:
    tag_id: int
    x: float                      # centroid, frame px
    y: float
    theta: float                  # radians, +x towards +y
    scale: float                  # reference px -> frame px
    score: float = 0.0


def _pattern_search(start: _Candidate, score, scales: tuple[float, float], steps: dict[str, float],
                    iterations: int) -> _Candidate:
    """The best pose found from ``start`` by a pattern search: each of x, y (frame px), theta
    (radians) and the scale (relative, kept within ``scales``) moved by its step either way, the
    first gain taken; with none, the steps halved down to 0.25 px, 0.25 deg and 0.4 %."""
    floor = {"x": 0.25, "y": 0.25, "theta": np.radians(0.25), "scale": 0.004}
    best = _Candidate(start.tag_id, start.x, start.y, start.theta, start.scale)
    best.score = score(best)
    for _ in range(iterations):
        moved = False
        for name in ("x", "y", "theta", "scale"):
            for sign in (1.0, -1.0):
                trial = _Candidate(best.tag_id, best.x, best.y, best.theta, best.scale)
                value = getattr(trial, name) + sign * steps[name] * (best.scale if name == "scale" else 1.0)
                if name == "scale" and not scales[0] <= value <= scales[1]:
                    continue
                setattr(trial, name, value)
                trial.score = score(trial)
                if trial.score > best.score:
                    best, moved = trial, True
                    break
        if not moved:
            if all(steps[n] <= floor[n] for n in steps):
                break
            steps = {n: max(v / 2, floor[n]) for n, v in steps.items()}
    return best


def _sparse(tpl: _Template, points: int) -> _Template:
    """``tpl`` with at most about ``points`` of its sample points, evenly taken (the segment
    method scores a pose many times; a few hundred points tell its colours and place)."""
    step = max(1, len(tpl.inside) // points)
    return replace(tpl, inside=np.ascontiguousarray(tpl.inside[::step]),
                   inside_lab=np.ascontiguousarray(tpl.inside_lab[::step]))


def _turned(cand: _Candidate) -> _Candidate:
    """The same pose turned by a half turn about the silhouette's centroid."""
    return _Candidate(cand.tag_id, cand.x, cand.y, cand.theta + np.pi, cand.scale)


@dataclass(frozen=True)
class _SegmentView:
    """What the ``"segment"`` method scores poses on, for one search window."""

    origin: np.ndarray            # window's top-left, frame px
    features: np.ndarray          # (h, w, 8) float32: weighted Lab, object mask, hands, the background's weighted Lab
    points: np.ndarray            # (N, 2) float32 object-mask pixels sampled, window px
    centroid: np.ndarray          # the mask's centroid, frame px
    axis: float                   # the mask's principal axis, radians
    elongated: bool = True        # the mask's principal axes differ by more than TaglessConfig.elongation

    @classmethod
    def of(cls, parts: ForegroundParts, origin: tuple[int, int], cfg: TaglessConfig) -> _SegmentView | None:
        """The view of ``parts`` (:class:`~handoverlib.frames.background.ForegroundParts`), or
        None when the object's mask is too small to hold a known object."""
        mask = parts.object
        ys, xs = np.nonzero(mask)
        if len(xs) < 1.5 * cfg.segment_min_area:
            return None
        features = np.dstack([parts.lab, mask.astype(np.float32), parts.skin.astype(np.float32), parts.room])
        step = max(1, len(xs) // cfg.segment_points)
        points = np.column_stack([xs[::step], ys[::step]]).astype(np.float32)
        m = cv2.moments(mask.astype(np.uint8), binaryImage=True)
        centroid = np.array([m["m10"] / m["m00"] + origin[0], m["m01"] / m["m00"] + origin[1]])
        axis = 0.5 * float(np.arctan2(2 * m["mu11"], m["mu20"] - m["mu02"]))
        common = np.sqrt(((m["mu20"] - m["mu02"]) / 2) ** 2 + m["mu11"] ** 2)
        major, minor = (m["mu20"] + m["mu02"]) / 2 + common, max((m["mu20"] + m["mu02"]) / 2 - common, 1e-9)
        return cls(np.asarray(origin, np.float32), features, points, centroid, axis,
                   bool(np.sqrt(major / minor) > cfg.elongation))


def _turn_degrees(a: float, b: float) -> float:
    return float(abs((np.degrees(a - b) + 180.0) % 360.0 - 180.0))


def _template_distinct(a: _Candidate, b: _Candidate, degrees: float, px: float) -> bool:
    return (a.tag_id != b.tag_id or _turn_degrees(a.theta, b.theta) > degrees
            or np.hypot(a.x - b.x, a.y - b.y) > px)


# ----------------------------------------------------------------------------- into the chain
def pose_as_tag(pose: TaglessPose, obj: ReferenceObject) -> TagDetection:
    """The tag a located object would show: its reference's tag corners and centre carried into
    the frame by the pose's homography (``decision_margin``: the pose's score).

    Given to :func:`~handoverlib.frames.extract.analyse_frame` as the frame's tags, it makes the
    tag path's chain (crop, homography, rotation, grasp, features) run unchanged: the homography
    it fits to these corners is the pose's, and so is the rotation.
    """
    corners = cv2.perspectiveTransform(np.asarray(obj.tag_corners, np.float64).reshape(-1, 1, 2), pose.homography)
    centre = cv2.perspectiveTransform(np.asarray(obj.tag_centre, np.float64).reshape(1, 1, 2), pose.homography)
    return TagDetection(obj.tag_id, corners.reshape(4, 2), centre.reshape(2), float(pose.score), 0)


def observe_tagless(frame: np.ndarray, locator: TaglessLocator, objects: Mapping[int, ReferenceObject],
                    detector: Detector, settings: ExtractionConfig = ExtractionConfig(),
                    previous: TaglessPose | None = None, background: np.ndarray | None = None,
                    hands: Sequence[SkinRange] = ()) -> tuple[FrameAnalysis, TaglessPose | None]:
    """The extraction chain on one unmirrored frame with the object found without its tag.

    ``background``: the recording's background over the locator's search window (the
    ``"segment"`` method's; :meth:`TaglessLocator.locate`). Its hands are what lies in the
    thesis's fixed skin range or in any of ``hands`` (the giver's and the receiver's calibrated
    ranges, once known: the fixed range misses a dark hand, and a calibrated one alone a part of
    a light hand the calibration did not see).

    The locator's pose becomes the frame's tag (:func:`pose_as_tag`) and
    :func:`~handoverlib.frames.extract.analyse_frame` does the rest, as for a tag. A miss is a
    rejection with its reason (``no-object-found``, ``ambiguous-pose``, ``frame-too-small``), and
    so is a pose whose tag place (the reference tag's centre, carried) lies outside the ROI, as a
    tag outside it is not seen (``no-object-found``).

    Returns
    -------
    FrameAnalysis, TaglessPose or None
        The analysis, and the pose to track from in the next frame (None after a miss).
    """
    found = locator.locate(frame, previous, background, (SkinRange(), *hands))
    if isinstance(found, TaglessMiss):
        return FrameAnalysis(Rejection(RejectionReason(found.reason), found.detail)), None
    tag = pose_as_tag(found, objects[found.tag_id])
    x0, y0, x1, y1 = settings.roi.bounds(frame.shape)
    if not (x0 <= tag.centre[0] < x1 and y0 <= tag.centre[1] < y1):
        return FrameAnalysis(Rejection(RejectionReason.NO_OBJECT_FOUND,
                                       f"object {found.tag_id} found with its tag place outside the ROI")), found
    return analyse_frame(frame, objects, detector, settings, tags=[tag]), found
