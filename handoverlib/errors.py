"""Named errors of handoverlib.

Every error the library raises on bad input derives from :class:`HandoverError`, so a caller can
catch the whole family at once. Per-frame problems during extraction are not raised: they are
returned as a :class:`handoverlib.frames.extract.Rejection` with a reason, so one bad frame never loses
the others.
"""


class HandoverError(Exception):
    """Base class of every error handoverlib raises on bad input."""


class UnreadableImageError(HandoverError):
    """An image file is missing, empty, truncated or not decodable."""


class ObjectsDatabaseError(HandoverError):
    """An ``objects.db`` file (or a reference image/mask it names) is malformed or missing."""


class DegenerateHomographyError(HandoverError):
    """Tag corners that do not define an invertible homography (collinear or repeated points)."""


class ProfileError(HandoverError):
    """A parameter profile with an unknown key, a wrong type or a missing data folder."""


class SettingsError(ProfileError, ValueError):
    """A settings value of the wrong type, outside its choices or bounds, or inconsistent with
    another: what every settings dataclass raises, whether built from a profile or from Python
    (:class:`handoverlib.config.Validated`). A :class:`ValueError` too, as a bad argument is."""


class CaptureError(HandoverError):
    """An RGB-D capture or prepared image of the wrong size, type or content (e.g. no object found)."""


class WeightsError(HandoverError):
    """A weights or model file that cannot be loaded safely or whose shapes do not fit the network."""


class DatasetError(HandoverError):
    """A training set that cannot be built or split as asked (too few images, classes or photographs)."""


class DeviceError(HandoverError, ValueError):
    """A compute device asked for that this machine does not have (``cuda`` without a GPU)."""


class ClusteringError(HandoverError, ValueError):
    """Input the clustering cannot work with (empty, NaN, too large to scale, fewer distinct samples
    than clusters, a bad ``k_range``), or a samples table or folder it cannot read or write.

    A :class:`ValueError` too, as scikit-learn expects of an estimator's bad input.
    """


class OutputError(HandoverError):
    """An output folder or file that cannot be written: read-only, not permitted, or the disk
    (or its quota) full; named before the work where it can be seen then, and whenever a write
    fails, with nothing half-written left behind."""


class BusyError(HandoverError):
    """An output another run is writing now (its lock is held): one run at a time per output."""
