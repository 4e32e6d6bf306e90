"""The digital twin of the thesis study: a synthetic handover study with ground truth.

``catalogue`` (the objects in mm), ``drawing`` and ``render`` (objects and markers drawn),
``behaviour`` (how people hand each object over: the latent truth), ``scene`` (the frames of a
handover), ``captures`` (RGB-D photographs), ``study`` (:func:`generate_study`, ``handover synth``)
and ``evaluate`` (the extraction measured against the truth).

:class:`SynthConfig` and :func:`generate_study` are imported on first use, so the drawing helpers
(``handoverlib.synth.render``) load without the whole generator.
"""
import importlib

_EXPORTS = {"SynthConfig": "study", "generate_study": "study", "ensure_study": "study"}

__all__ = sorted(_EXPORTS)


def __getattr__(name):
    if name in _EXPORTS:
        return getattr(importlib.import_module(f"handoverlib.synth.{_EXPORTS[name]}"), name)
    raise AttributeError(f"module 'handoverlib.synth' has no attribute {name!r}")
