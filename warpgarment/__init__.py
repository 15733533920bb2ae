"""warpgarment: garment recovery from a single image, on Warp cloth physics (CPU).

Importing this package does no work. The physics lives in ``sim``, USD writing in ``usd_export``.
"""

__version__ = "0.1.0"
__all__ = ["__version__"]
