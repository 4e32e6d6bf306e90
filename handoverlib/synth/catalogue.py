"""The objects of the twin: the thesis's 15 training and 12 test objects, built from primitives.

Each object is described in millimetres in its **reference pose** (standing up, or head upwards
for objects laid down): x across, y along the object from its top (0) to its bottom (``length``),
x = 0 on the object's axis. Colours are BGR. ``material`` "glass" parts are see-through in
frames and return almost no depth in captures.
"""
from __future__ import annotations

from dataclasses import dataclass

Colour = tuple[int, int, int]


@dataclass(frozen=True)
class Part:
    """One primitive: ``kind`` is "rect" (x0, y0, x1, y1, corner radius), "ellipse" (cx, cy, rx,
    ry), "poly" (x0, y0, x1, y1, ...) or "ring" (cx, cy, rx, ry, thickness); all in mm."""

    kind: str
    geometry: tuple[float, ...]
    colour: Colour
    material: str = "opaque"     # opaque | glass | metal


@dataclass(frozen=True)
class ObjectSpec:
    """An object of the study: identity, shape in mm, tag placement and true handover class."""

    tag_id: int
    name: str
    parts: tuple[Part, ...]
    tag_at: tuple[float, float]      # tag centre, mm in object coordinates
    thickness_mm: float              # height above the table when lying in a capture
    handover_class: str              # the twin's truth; A thin tools, B containers, C/D/E outliers
    behaviour: str                   # key of the handover behaviour (see behaviour.py)
    training: bool = True
    tag_mm: float = 42.0

    @property
    def length_mm(self) -> float:
        return max(_extent(p)[3] for p in self.parts)

    @property
    def extent_mm(self) -> tuple[float, float, float, float]:
        """(x0, y0, x1, y1) of all parts."""
        boxes = [_extent(p) for p in self.parts]
        return (min(b[0] for b in boxes), min(b[1] for b in boxes),
                max(b[2] for b in boxes), max(b[3] for b in boxes))


def _extent(p: Part) -> tuple[float, float, float, float]:
    g = p.geometry
    if p.kind == "rect":
        return g[0], g[1], g[2], g[3]
    if p.kind in ("ellipse", "ring"):
        return g[0] - g[2], g[1] - g[3], g[0] + g[2], g[1] + g[3]
    xs, ys = g[0::2], g[1::2]
    return min(xs), min(ys), max(xs), max(ys)


def rect(x0, y0, x1, y1, colour, material="opaque", radius=0.0) -> Part:
    return Part("rect", (x0, y0, x1, y1, radius), colour, material)


def centred(width, y0, y1, colour, material="opaque", radius=0.0) -> Part:
    return rect(-width / 2, y0, width / 2, y1, colour, material, radius)


def poly(points, colour, material="opaque") -> Part:
    return Part("poly", tuple(v for pt in points for v in pt), colour, material)


def ellipse(cx, cy, rx, ry, colour, material="opaque") -> Part:
    return Part("ellipse", (cx, cy, rx, ry), colour, material)


def ring(cx, cy, rx, ry, thickness, colour, material="opaque") -> Part:
    return Part("ring", (cx, cy, rx, ry, thickness), colour, material)


STEEL, DARK_STEEL = (190, 190, 185), (120, 120, 118)
BLACK, RED, BLUE, GREEN = (40, 40, 45), (40, 40, 190), (170, 90, 30), (60, 140, 50)
GLASS, GREEN_GLASS = (150, 135, 110), (50, 100, 30)

TRAINING: tuple[ObjectSpec, ...] = (
    ObjectSpec(2, "hammer", (centred(110, 0, 30, DARK_STEEL, "metal", 4), centred(26, 30, 330, BLACK, radius=8),
                             centred(30, 200, 330, RED, radius=10)), (0, 120), 30, "A", "tool"),
    ObjectSpec(3, "pen", (centred(12, 0, 140, BLUE, radius=5), centred(4, 5, 50, STEEL, "metal")), (0, 70), 12, "A", "tool"),
    ObjectSpec(4, "scalpel", (poly([(0, 0), (6, 12), (5, 40), (-5, 40)], STEEL, "metal"),
                              centred(12, 40, 150, DARK_STEEL, "metal", 3)), (0, 95), 8, "A", "tool"),
    ObjectSpec(5, "scissors", (poly([(-3, 0), (3, 0), (9, 110), (-9, 110)], STEEL, "metal"),
                               ring(-22, 128, 20, 24, 8, RED), ring(22, 128, 20, 24, 8, RED)), (0, 92), 10, "A", "tool"),
    ObjectSpec(12, "knife", (poly([(0, 0), (14, 30), (14, 170), (-12, 170), (-12, 40)], STEEL, "metal"),
                             centred(24, 170, 280, BLACK, radius=6)), (0, 150), 20, "A", "tool"),
    ObjectSpec(14, "screwdriver", (centred(7, 0, 110, STEEL, "metal"), centred(32, 110, 210, (30, 170, 220), radius=12)),
               (0, 150), 32, "A", "tool"),
    ObjectSpec(15, "can", (centred(66, 0, 122, BLUE, radius=6), centred(60, 0, 8, STEEL, "metal", 3)), (0, 62), 66, "B", "container"),
    ObjectSpec(16, "box", (centred(160, 0, 95, (150, 60, 140), radius=3), centred(150, 35, 60, GREEN)), (0, 47), 40, "C", "box"),
    ObjectSpec(17, "cutters", (poly([(-14, 0), (14, 0), (12, 50), (-12, 50)], DARK_STEEL, "metal"),
                               poly([(-10, 50), (-4, 50), (-34, 190), (-48, 186)], RED),
                               poly([(4, 50), (10, 50), (48, 186), (34, 190)], RED)), (0, 100), 14, "D", "cutters"),
    ObjectSpec(18, "tube", (poly([(-26, 0), (26, 0), (30, 175), (-30, 175)], (235, 235, 230)),
                            centred(22, 175, 195, GREEN, radius=3), centred(44, 60, 100, (40, 150, 60))), (0, 120), 30, "E", "tube"),
    ObjectSpec(19, "pitcher", (centred(110, 0, 140, GLASS, "glass", 10), ring(70, 60, 26, 38, 9, GLASS, "glass")),
               (0, 80), 110, "B", "handled"),
    ObjectSpec(20, "glass", (poly([(-36, 0), (36, 0), (30, 100), (-30, 100)], GLASS, "glass"),), (0, 55), 72, "B", "container"),
    ObjectSpec(21, "bottle", (centred(24, 0, 70, GREEN_GLASS, "glass", 4), poly([(-12, 70), (12, 70), (35, 110), (-35, 110)], GREEN_GLASS, "glass"),
                              centred(70, 110, 250, GREEN_GLASS, "glass", 8), centred(68, 140, 200, (230, 230, 225))), (0, 170), 70, "B", "bottle"),
    ObjectSpec(22, "brush", (centred(34, 0, 70, (40, 40, 40), radius=6), centred(20, 70, 270, BLUE, radius=8)), (0, 140), 20, "A", "tool"),
    ObjectSpec(23, "cup", (centred(80, 0, 92, (225, 225, 230), radius=8), ring(55, 42, 20, 28, 8, (225, 225, 230))),
               (0, 46), 80, "B", "handled"),
)

TEST: tuple[ObjectSpec, ...] = (
    ObjectSpec(100, "beer glass", (poly([(-40, 0), (40, 0), (32, 160), (-32, 160)], GLASS, "glass"),), (0, 80), 80, "B", "container", False),
    ObjectSpec(101, "bottle", (centred(26, 0, 80, (60, 110, 40), "glass", 4), centred(70, 80, 270, (60, 110, 40), "glass", 10)),
               (0, 180), 70, "B", "bottle", False),
    ObjectSpec(102, "carafe", (centred(40, 0, 60, GLASS, "glass", 5), poly([(-20, 60), (20, 60), (60, 130), (55, 230), (-55, 230), (-60, 130)], GLASS, "glass")),
               (0, 160), 120, "B", "container", False),
    ObjectSpec(103, "cup", (centred(85, 0, 95, (60, 60, 170), radius=8), ring(58, 45, 20, 28, 8, (60, 60, 170))), (0, 47), 85, "B", "handled", False),
    ObjectSpec(104, "fork", (centred(26, 0, 50, STEEL, "metal", 3), centred(10, 50, 195, STEEL, "metal", 4)), (0, 120), 4, "A", "tool", False),
    ObjectSpec(105, "glass", (poly([(-34, 0), (34, 0), (30, 95), (-30, 95)], GLASS, "glass"),), (0, 50), 68, "B", "container", False),
    ObjectSpec(106, "knife", (poly([(0, 0), (10, 20), (10, 120), (-8, 120)], STEEL, "metal"), centred(18, 120, 220, DARK_STEEL, "metal", 5)),
               (0, 160), 10, "A", "tool", False),
    ObjectSpec(107, "scissors", (poly([(-2, 0), (-8, 80), (0, 92)], STEEL, "metal"), poly([(2, 0), (8, 80), (0, 92)], STEEL, "metal"),
                                 ring(-20, 106, 18, 22, 7, BLACK), ring(20, 106, 18, 22, 7, BLACK)), (0, 50), 10, "A", "tool", False),
    ObjectSpec(108, "spatula", (centred(70, 0, 90, BLACK, radius=8), centred(22, 90, 300, BLACK, radius=6)), (0, 180), 10, "A", "tool", False),
    ObjectSpec(109, "spoon", (ellipse(0, 30, 20, 30, STEEL, "metal"), centred(10, 55, 185, STEEL, "metal", 4)), (0, 120), 8, "A", "tool", False),
    ObjectSpec(110, "wine glass", (poly([(-38, 0), (38, 0), (30, 80), (-30, 80)], GLASS, "glass"), centred(8, 80, 170, GLASS, "glass"),
                                   ellipse(0, 172, 36, 6, GLASS, "glass")), (0, 40), 76, "B", "container", False),
    ObjectSpec(111, "wooden spoon", (ellipse(0, 35, 26, 35, (90, 150, 200)), centred(16, 65, 300, (90, 150, 200), radius=6)),
               (0, 180), 12, "A", "tool", False),
)

CATALOGUE: dict[int, ObjectSpec] = {o.tag_id: o for o in TRAINING + TEST}
