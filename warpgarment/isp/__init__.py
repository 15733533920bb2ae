"""The ISP shape prior: implicit sewing patterns per category (panels as a signed distance and seam
labels over UV space, a UV -> 3D map of the rest state), meshing and sewing of predicted panels,
latent fitting to occupancy, the category prototype, and the skinning field."""

from .model import ISPConfig
from .prior import Panels, ShapePrior
from .skinning import SkinningField
from .train import TrainSettings, chamfer_x1e3, eval_isp, train_isp

__all__ = ["ISPConfig", "Panels", "ShapePrior", "SkinningField", "TrainSettings", "chamfer_x1e3",
           "eval_isp", "train_isp"]
