"""The fitter: from one image's normal map, mask and body to a fitted garment (D's prediction,
stage A fine-tuning D's point MLP, stage B refining the vertices, then settling to rest)."""

from .fitter import FitResult, StageResult, fit
from .losses import ImageTarget, image_losses
from .observation import Observation
from .settings import (CATEGORY_OVERRIDES, STAGE_A, STAGE_B, FitSettings, SettleSettings,
                       StageSettings, parse_overrides)

__all__ = ["CATEGORY_OVERRIDES", "STAGE_A", "STAGE_B", "FitResult", "FitSettings", "ImageTarget",
           "Observation", "SettleSettings", "StageResult", "StageSettings", "fit",
           "image_losses", "parse_overrides"]
