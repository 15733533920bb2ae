"""The deformation model D: image-conditioned occupancy and displacement over the UV space of a
category's shape prior (pixel-aligned features of a normal map and of the body's front and back
maps, at the skinned prototype), its training and evaluation."""

from .model import DeformConfig, DeformNet
from .predict import DeformationModel, Points, Prediction, Prototype
from .train import DeformSettings, eval_deform, train_deform

__all__ = ["DeformConfig", "DeformNet", "DeformSettings", "DeformationModel", "Points",
           "Prediction", "Prototype", "eval_deform", "train_deform"]
