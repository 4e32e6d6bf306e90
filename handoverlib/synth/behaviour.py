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

from dataclasses import dataclass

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
    alternative: "Behaviour | None" = None   # a second style (cup and pitcher: by the handle)
    alternative_p: float = 0.0


#: Thin tools are held out horizontally, handle towards the receiver (right), the giver holding
#: the head; containers upright, held from the giver's side; the outliers each their own way.
#: The outliers: the box upright, held at its end; the cutters turned over, held by the jaw;
#: the tube laid across, held at its cap.
BEHAVIOURS: dict[str, Behaviour] = {
    "tool": Behaviour(rotation=-90, rotation_sd=7, u=0.0, t=0.14, cover_u=1.4, cover_t=0.2),
    "container": Behaviour(rotation=0, rotation_sd=6, u=-0.2, t=0.82, cover_u=0.75, cover_t=0.32),
    "bottle": Behaviour(rotation=0, rotation_sd=6, u=-0.2, t=0.84, cover_u=0.75, cover_t=0.22),
    "handled": Behaviour(rotation=0, rotation_sd=16, u=-0.2, t=0.82, cover_u=0.75, cover_t=0.32,
                         alternative=Behaviour(rotation=20, rotation_sd=25, u=0.25, t=0.3,
                                               cover_u=0.5, cover_t=0.5), alternative_p=0.4),
    "box": Behaviour(rotation=20, rotation_sd=7, u=-0.36, t=0.5, cover_u=0.28, cover_t=1.2),
    "cutters": Behaviour(rotation=155, rotation_sd=6, u=0.0, t=0.2, cover_u=1.3, cover_t=0.3),
    "tube": Behaviour(rotation=90, rotation_sd=7, u=0.0, t=0.88, cover_u=1.4, cover_t=0.22),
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
        from ..thesis import SKIN_YCRCB_MAX, SKIN_YCRCB_MIN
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
class Grasp:
    """One hand on the object, normalised object coordinates (see the module docstring)."""

    u: float
    t: float
    cover_u: float
    cover_t: float


@dataclass(frozen=True)
class Handover:
    """The latent truth of one handover."""

    rotation: float          # degrees, at the handover moment
    giver_grasp: Grasp
    receiver_grasp: Grasp
    style: str               # "main" or "alternative"


def sample_handover(behaviour: Behaviour, giver: Participant, rng: np.random.Generator) -> Handover:
    """Draw one handover of an object with ``behaviour`` by ``giver``."""
    style = "main"
    if behaviour.alternative is not None and rng.random() < behaviour.alternative_p:
        behaviour, style = behaviour.alternative, "alternative"
    sd = behaviour.position_sd
    rotation = behaviour.rotation + giver.rotation_bias + rng.normal(0, behaviour.rotation_sd)
    scale = giver.hand_scale
    giver_grasp = Grasp(u=float(behaviour.u + rng.normal(0, sd)),
                        t=float(np.clip(behaviour.t + giver.t_bias + rng.normal(0, sd), 0.05, 0.95)),
                        cover_u=float(behaviour.cover_u * scale), cover_t=float(behaviour.cover_t * scale * rng.uniform(0.9, 1.1)))
    # the receiver takes the part the giver left free
    if abs(behaviour.t - 0.5) > 0.2:
        receiver = Grasp(u=0.0, t=float(np.clip(1 - giver_grasp.t, 0.1, 0.9)), cover_u=1.3, cover_t=0.22)
    else:
        receiver = Grasp(u=-giver_grasp.u, t=giver_grasp.t, cover_u=giver_grasp.cover_u, cover_t=giver_grasp.cover_t)
    return Handover(rotation=float((rotation + 180) % 360 - 180), giver_grasp=giver_grasp,
                    receiver_grasp=receiver, style=style)
