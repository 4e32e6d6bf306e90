"""The capture rig of the twin's RGB-D captures: what it randomises, in which ranges (thesis 3.4).

The thesis photographed its training and test objects top-down on white paper on a table
(its published test images show it: a bright, nearly uniform background, the table's depth in
the blue channel). The twin renders that rig by default (:mod:`handoverlib.synth.captures`) and
randomises, within physically plausible ranges, everything that must not decide the class
(:class:`CaptureRigConfig`): the background (white paper with its tone and wrinkles, the author's dark
cutting mat of the published Kinect shots, a bare wooden table), the light (exposure, colour, a
sunlit band and a shadow from the window, a gradient), the camera (height, hence scale, and tilt),
sensor noise, depth artefacts and JPEG quality. :meth:`CaptureRigConfig.without` fixes some of them (the
ablations), :meth:`CaptureRigConfig.dark_mat` is the twin's rig before it shot like the thesis.
"""
from __future__ import annotations

from dataclasses import dataclass, fields, replace

from handoverlib.config import Validated, bounded
from handoverlib.errors import SettingsError

BACKGROUNDS = ("paper", "mat", "wood")


@dataclass(frozen=True)
class CaptureRigConfig(Validated):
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
        absolute deviation of green around its local background
        (:func:`~handoverlib.rgbd.mask.backgrounds`), which this range matches on the twin's
        prepared captures (``tools/glass_statistics.py``; the ranges measured are in the research
        log).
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
    tagged_test_captures : bool
        Also shoot every test capture of a new object with its tag on (the same scene, drawn
        from the same seed: ``test-captures-tagged/``), and write the new objects' references
        (``test-objects/``): what a robot that finds a tag on a new object uses.
    """

    backgrounds: tuple[tuple[str, float], ...] = (("paper", 0.7), ("mat", 0.15), ("wood", 0.15))
    camera_height_mm: tuple[float, float] = bounded((600.0, 800.0), min=100, max=5000)
    tilt_mm_per_px: float = bounded(0.45, min=0, max=10)
    paper_tone: tuple[float, float] = bounded((165.0, 235.0), min=0, max=255)
    wrinkles: bool = True
    exposure: tuple[float, float] = bounded((0.72, 1.05), above=0, max=4)
    light_tint: float = bounded(0.08, min=0, max=1)
    sun_band: float = bounded(0.5, min=0, max=1)
    shadow_band: float = bounded(0.4, min=0, max=1)
    colour_noise: tuple[float, float] = bounded((4.0, 8.0), min=0, max=100)
    depth_noise: tuple[float, float] = bounded((0.5, 3.0), min=0, max=100)
    edge_dropout: tuple[float, float] = bounded((0.1, 0.6), min=0, max=1)
    flying_pixels: float = bounded(0.3, min=0, max=1)
    glass_visibility: tuple[float, float] = bounded((0.02, 0.12), min=0, max=1)
    glass_holes: tuple[float, float] = bounded((0.005, 0.05), min=0, max=1)
    glass_rim_dropout: float = bounded(0.04, min=0, max=1)
    glass_rim_gaps: tuple[float, float] = bounded((0.3, 0.7), min=0, max=1)
    glass_multipath: float = bounded(0.05, min=0, max=1)
    glass_edge_flies: bool = False
    glass_rim: tuple[float, float] = bounded((0.8, 1.1), min=0, max=4)
    specular: float = bounded(0.7, min=0, max=1)
    jpeg_quality: tuple[int, int] = bounded((75, 95), min=1, max=100)
    tag_share: float = bounded(0.5, min=0, max=1)
    tagged_test_captures: bool = True
    far_border: float = bounded(0.9, min=0, max=1)
    object_colour: float = bounded(0.6, min=0, max=1)
    metal_reflection: tuple[float, float] = bounded((0.3, 1.1), min=0, max=4)
    registered: bool = True
    speckle: tuple[float, float] = bounded((0.0001, 0.001), min=0, max=1)

    def check(self):
        kinds = [k for k, _ in self.backgrounds]
        unknown = sorted(set(kinds) - set(BACKGROUNDS))
        if unknown or not kinds:
            raise SettingsError(f"capture backgrounds {unknown or kinds}: use {', '.join(BACKGROUNDS)}")
        if not all(0 <= p <= 1 for _, p in self.backgrounds) or sum(p for _, p in self.backgrounds) <= 0:
            raise SettingsError("capture background probabilities must be from 0 to 1 and not all 0")
        if not 0.0 <= self.glass_rim_gaps[0] <= self.glass_rim_gaps[1] <= 1.0:
            raise SettingsError(f"capture rig glass_rim_gaps {self.glass_rim_gaps}: shares of the rim, from 0 to 1")
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name != "backgrounds" and isinstance(value, tuple) and value[0] > value[1]:
                raise SettingsError(f"capture rig {f.name}: range {value} runs backwards")

    @classmethod
    def dark_mat(cls) -> CaptureRigConfig:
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

    def without(self, *names: str) -> CaptureRigConfig:
        """This rig with the named randomisations fixed at a neutral value (for ablations):
        ``"background"`` (paper only), ``"light"``, ``"camera"``, ``"depth"``, ``"glass"``, ``"colour"`` (the object's), ``"registration"`` (off), ``"jpeg"``.

        ``"glass"`` fixes the glass's look at the twin's before the thesis rig (the dark-mat
        glass: opaque-looking, visibility 0.45, 85% of it without depth, a whole rim with flying
        pixels all round), not only its randomisation."""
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

    def for_reference_shot(self, height_mm: float) -> CaptureRigConfig:
        """This rig for the photograph a reference object is cut from: the camera at
        ``height_mm`` (:func:`~handoverlib.synth.captures.shot_height_mm`), the object in its
        reference colours (no recolouring, metal at its own brightness)."""
        return replace(self, camera_height_mm=(height_mm, height_mm), object_colour=0.0, metal_reflection=(1.0, 1.0))
