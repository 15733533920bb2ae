"""The fitter: from one image's normal map, mask and body to a fitted garment (D's prediction,
stage A fine-tuning D's point MLP, stage B refining the vertices)."""

from .fitter import STAGE_A, STAGE_B, FitResult, Observation, StageResult, StageSettings, fit
from .losses import ImageTarget, image_losses

__all__ = ["STAGE_A", "STAGE_B", "FitResult", "ImageTarget", "Observation", "StageResult",
           "StageSettings", "fit", "image_losses"]
