"""bpy-free engine: model, losses, graph priors, mesh generation, envelope, I/O and CLI."""

from .engine import model_info, skeletonize
from .envelope import envelope
from .net.weights import WeightsError
from .prepare import InputError
from .skeletal_mesh import SkeletalMesh

__all__ = ["InputError", "SkeletalMesh", "WeightsError", "envelope", "model_info", "skeletonize"]
