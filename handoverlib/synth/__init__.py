"""The digital twin of the thesis study: a synthetic handover study with ground truth.

See :func:`handoverlib.synth.study.generate_study` and ``handover synth``.
"""
from handoverlib.synth.study import SynthConfig, generate_study

__all__ = ["SynthConfig", "generate_study"]
