"""handoverlib: learning handover settings from observation.

A reproducible implementation of the master's thesis "learning handover settings from
observation": AprilTags and skin colour turn Kinect frames of human handovers into grasp and
orientation features, PCA + k-means turn those into handover classes, a classifier predicts the
class of unseen objects from colour + depth photographs, and the class's handover setting is
placed on them.

Every stage is a subpackage taking plain data in and giving plain data out; the layers and the
data flow are described in the repository's ``docs/design.md``.
"""
import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
