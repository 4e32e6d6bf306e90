"""The digital twin of the thesis study: a synthetic handover study with ground truth.

``catalogue`` (the objects in mm), ``drawing`` and ``render`` (objects and markers drawn),
``behaviour`` (how people hand each object over: the latent truth), ``scene`` (the frames of a
handover), ``rig`` (the RGB-D capture rig's settings and randomisations), ``captures`` (RGB-D
photographs), ``truth`` (the truth tables: true geometry, grasps, capture settings), ``study``
(:class:`SynthConfig`, :func:`generate_study`, ``handover synth``), ``evaluate`` (the extraction
measured against the truth), ``figures`` (its plots) and ``export`` (the twin's study as a lab
would have it, without truth or reference objects: the user guide's worked example).

:class:`SynthConfig` and :func:`generate_study` are imported on first use, so the drawing helpers
(``handoverlib.synth.render``) load without the whole generator.
"""
from handoverlib._lazy import lazy_exports

_EXPORTS = {"study": ("SynthConfig", "ensure_study", "generate_study"),
            "export": ("ExportedStudy", "export_as_user")}
__getattr__, __dir__, __all__ = lazy_exports(__name__, _EXPORTS)
