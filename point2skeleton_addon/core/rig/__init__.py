"""The rig layout: bones along the limbs of the skinned surface, and their skin weights."""

from .build import Bones, Rig, RigOptions, build_rig, component_roots, implausible_weights

__all__ = ["Bones", "Rig", "RigOptions", "build_rig", "component_roots", "implausible_weights"]
