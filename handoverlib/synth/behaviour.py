"""How people hand objects over: the latent truth the pipeline must rediscover from pixels.

A grasp is a band of the hand across the object, in **normalised object coordinates** of the
reference pose: ``u`` across the object (-0.5 left edge .. 0.5 right edge), ``t`` along it
(0 top .. 1 bottom), and its size as fractions of the object's width (``cover_u``) and length
(``cover_t``). The presented rotation is the in-plane angle of the object in the frame, degrees,
positive clockwise on screen (the library's convention). The giver stands on the left of the
(flipped) frame, the receiver on the right.

Per object a behaviour (means and spreads), per participant a bias, per handover noise.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np


@dataclass(frozen=True)
class Behaviour:
    """Means and standard deviations of a handover style (degrees and normalised units)."""

    rotation: float
    rotation_sd: float
    u: float
    t: float
    cover_u: float
    cover_t: float
    position_sd: float = 0.04
    cover_sd: float = 0.06                     # per-handover spread of the coverage (log scale)
    from_centre: float | None = None           # grasp this far (fraction of the diagonal) from the
                                               # balance point, towards ``towards``, instead of at u, t
    towards: tuple[float, float] = (0.0, -1.0)  # direction of that offset, reference px (x right, y down)
    cover_area: float | None = None            # the fist covers this share of the object's area
                                               # (replaces ``cover_t``; thin tools)
    receiver_side: bool = False                # the receiver takes the other side (else the far end)
    alternative: "Behaviour | None" = None   # a second style (cup and pitcher: by the handle)
    alternative_p: float = 0.0


#: Thin tools are held out horizontally, handle towards the receiver (right), the giver holding
#: the head end, a third of a diagonal from the balance point, the fist covering 15% of the
#: object; containers upright, held low on the giver's side, a third of a diagonal from the
#: balance point. Placing grasps relative to the balance point (not at fixed fractions of the
#: length) gives objects of one class one handover style whatever their shape, as people adapt
#: their hold to where an object balances. The outliers each their own way: the box tilted,
#: held at its end; the cutters turned over, held by the jaw; the tube upside down, by its cap.
_CONTAINER = dict(rotation=0, rotation_sd=6, u=-0.2, t=0.82, cover_u=0.75, from_centre=0.33, towards=(-0.5, 0.87))
BEHAVIOURS: dict[str, Behaviour] = {
    "tool": Behaviour(rotation=-90, rotation_sd=7, u=0.0, t=0.14, cover_u=2.5, cover_t=0.2, from_centre=0.32,
                      cover_area=0.15),
    "container": Behaviour(**_CONTAINER, cover_t=0.32),
    "bottle": Behaviour(**_CONTAINER, cover_t=0.22),
    "handled": Behaviour(**{**_CONTAINER, "rotation_sd": 16}, cover_t=0.32,
                         alternative=Behaviour(rotation=20, rotation_sd=25, u=0.25, t=0.3,
                                               cover_u=0.5, cover_t=0.5), alternative_p=0.4),
    "box": Behaviour(rotation=55, rotation_sd=7, u=-0.36, t=0.5, cover_u=0.28, cover_t=1.2, receiver_side=True),
    "cutters": Behaviour(rotation=155, rotation_sd=6, u=0.0, t=0.2, cover_u=1.3, cover_t=0.3),
    "tube": Behaviour(rotation=-135, rotation_sd=7, u=0.0, t=0.88, cover_u=1.4, cover_t=0.22),
}


@dataclass(frozen=True)
class Participant:
    """A volunteer: skin tone in YCrCb (OpenCV, 0-255), hand scale, handedness, clothing colour."""

    pid: int
    skin_ycrcb: tuple[int, int, int]
    hand_scale: float
    left_handed: bool
    sleeve_bgr: tuple[int, int, int]
    rotation_bias: float        # degrees added to every presentation
    t_bias: float               # shift of the grasp along the object

    @property
    def in_thesis_skin_range(self) -> bool:
        from handoverlib.thesis import SKIN_YCRCB_MAX, SKIN_YCRCB_MIN
        return all(lo + 4 <= v <= hi - 4 for v, lo, hi in zip(self.skin_ycrcb, SKIN_YCRCB_MIN, SKIN_YCRCB_MAX))


#: Skin tones: most inside the thesis's fixed YCrCb range, three outside it (very dark, very
#: red, very pale-yellow), which is why the thesis tuned the range per person.
SKIN_TONES: tuple[tuple[int, int, int], ...] = (
    (175, 150, 110), (160, 155, 105), (140, 152, 108), (120, 158, 102), (185, 146, 112),
    (150, 160, 100), (105, 156, 106), (60, 150, 112), (170, 178, 98), (200, 140, 74),
    (130, 148, 114),
)


def make_participants(n: int, rng: np.random.Generator) -> list[Participant]:
    """``n`` participants (tones cycle through :data:`SKIN_TONES`)."""
    out = []
    for pid in range(n):
        sleeve = tuple(int(v) for v in rng.choice([(60, 40, 30), (40, 40, 40), (120, 70, 30), (30, 90, 30),
                                                   (150, 150, 150), (40, 30, 110), (100, 60, 90)]))
        out.append(Participant(pid=pid, skin_ycrcb=SKIN_TONES[pid % len(SKIN_TONES)],
                               hand_scale=float(rng.uniform(0.9, 1.12)), left_handed=bool(rng.random() < 0.15),
                               sleeve_bgr=sleeve, rotation_bias=float(rng.normal(0, 4)),
                               t_bias=float(rng.normal(0, 0.025))))
    return out


@dataclass(frozen=True)
class TrueGrasp:
    """Where one hand really holds the object: the twin's latent truth, in normalised object
    coordinates (see the module docstring).

    What the pipeline measures from pixels is :class:`handoverlib.frames.grasp.Grasp` (the grasp
    rectangle of the skin segmentation, px); this is the truth it is scored against.

    Attributes
    ----------
    u, t : float
        Centre of the hand across (-0.5 .. 0.5) and along (0 top .. 1 bottom) the object.
    cover_u, cover_t : float
        Size of the hand as fractions of the object's width and length.
    """

    u: float
    t: float
    cover_u: float
    cover_t: float


@dataclass(frozen=True)
class Handover:
    """The latent truth of one handover."""

    rotation: float          # degrees, at the handover moment
    giver_grasp: TrueGrasp
    receiver_grasp: TrueGrasp
    style: str               # "main" or "alternative"


@dataclass(frozen=True)
class ObjectGeometry:
    """What a hand adapts to: the balance point along the object (normalised ``t``), the diagonal
    over the length, and each row's share of the object's area (top to bottom)."""

    balance_u: float
    balance_t: float
    width_px: float
    length_px: float
    row_share: np.ndarray

    def grasp_position(self, distance: float, towards: tuple[float, float]) -> tuple[float, float]:
        """(u, t) of the point ``distance`` diagonals from the balance point in direction ``towards``."""
        direction = np.asarray(towards, np.float64) / np.hypot(*towards)
        offset = distance * np.hypot(self.width_px, self.length_px) * direction
        return self.balance_u + offset[0] / self.width_px, self.balance_t + offset[1] / self.length_px

    def band_height(self, t: float, share: float) -> float:
        """Height (normalised ``t``) of the band centred at ``t`` whose bounding rectangle on the
        object (band height x widest row in it) is ``share`` of the object's area: the grasp
        rectangle a skin segmentation reports."""
        n = len(self.row_share)
        centre = int(np.clip(round(t * n), 0, n - 1))
        half = 0
        while half < n:
            rows = self.row_share[max(0, centre - half):centre + half + 1]
            if len(rows) * rows.max() >= share:
                break
            half += 1
        return (2 * half + 1) / n


def mean_grasp(behaviour: Behaviour, geometry: ObjectGeometry | None = None) -> TrueGrasp:
    """The grasp of ``behaviour`` before any person's bias or noise (hand scale 1): where it sits
    on an object of ``geometry`` when the behaviour adapts to the object (``from_centre``,
    ``cover_area``)."""
    u, t, cover_t = behaviour.u, behaviour.t, behaviour.cover_t
    if geometry is not None and behaviour.from_centre is not None:
        u, t = geometry.grasp_position(behaviour.from_centre, behaviour.towards)
    if geometry is not None and behaviour.cover_area is not None:
        cover_t = geometry.band_height(t, behaviour.cover_area)
    return TrueGrasp(u=float(u), t=float(t), cover_u=float(behaviour.cover_u), cover_t=float(cover_t))


def receiver_grasp(behaviour: Behaviour, giver: TrueGrasp) -> TrueGrasp:
    """Where the receiver takes the object the giver holds at ``giver``: the other side of an
    object held at its side (the box), else the far end of its length, well clear of the
    giver's hand, with a grip like the giver's."""
    if behaviour.receiver_side:
        return TrueGrasp(u=-giver.u, t=giver.t, cover_u=giver.cover_u, cover_t=giver.cover_t)
    far = 1 - giver.t if abs(1 - 2 * giver.t) >= 0.4 else (0.88 if giver.t < 0.5 else 0.12)
    return TrueGrasp(u=0.0, t=float(np.clip(far, 0.1, 0.9)), cover_u=max(1.3, giver.cover_u),
                     cover_t=max(0.22, giver.cover_t))


def true_setting(behaviour: Behaviour, geometry: ObjectGeometry | None = None) -> Handover:
    """The true handover setting of an object: its behaviour's main style with no person's bias
    and no noise (what the twin scores a predicted setting against)."""
    giver = mean_grasp(behaviour, geometry)
    giver = replace(giver, t=float(np.clip(giver.t, 0.05, 0.95)))
    return Handover(rotation=float((behaviour.rotation + 180) % 360 - 180), giver_grasp=giver,
                    receiver_grasp=receiver_grasp(behaviour, giver), style="main")


def sample_handover(behaviour: Behaviour, giver: Participant, rng: np.random.Generator,
                    geometry: ObjectGeometry | None = None) -> Handover:
    """Draw one handover of an object with ``behaviour`` by ``giver``.

    Behaviours with ``from_centre`` or ``cover_area`` adapt the grasp to the object's ``geometry``.
    """
    style = "main"
    if behaviour.alternative is not None and rng.random() < behaviour.alternative_p:
        behaviour, style = behaviour.alternative, "alternative"
    mean = mean_grasp(behaviour, geometry)
    sd = behaviour.position_sd
    rotation = behaviour.rotation + giver.rotation_bias + rng.normal(0, behaviour.rotation_sd)
    scale = giver.hand_scale
    giver_grasp = TrueGrasp(u=float(mean.u + rng.normal(0, sd)),
                            t=float(np.clip(mean.t + giver.t_bias + rng.normal(0, sd), 0.05, 0.95)),
                            cover_u=float(mean.cover_u * scale),
                            cover_t=float(mean.cover_t * scale * np.exp(rng.normal(0, behaviour.cover_sd))))
    return Handover(rotation=float((rotation + 180) % 360 - 180), giver_grasp=giver_grasp,
                    receiver_grasp=receiver_grasp(behaviour, giver_grasp), style=style)
