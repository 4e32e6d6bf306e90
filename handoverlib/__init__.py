"""handoverlib: learning handover settings from observation.

A reproducible implementation of the master's thesis "learning handover settings from
observation": AprilTags and skin colour turn Kinect frames of human handovers into grasp and
orientation features, PCA + k-means turn those into handover classes, and a CNN learns to predict
the class of unseen objects from colour + depth photographs.

Every stage is a small module taking plain data in and giving plain data out; see DESIGN.md.
"""
import logging

__version__ = "0.1.0"

logging.getLogger(__name__).addHandler(logging.NullHandler())
