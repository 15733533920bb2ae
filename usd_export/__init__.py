"""USD stages for garments and bodies: writing, reading back and validating.

Depends on numpy and OpenUSD (usd-core) only; pxr is imported when a stage is written or read.
"""

from .asset import MeshAsset, Skeleton, validate_asset
from .stage import NAMESPACE, read_stage, validation_errors, write_stage

__all__ = ["NAMESPACE", "MeshAsset", "Skeleton", "read_stage", "validate_asset", "validation_errors",
           "write_stage"]
