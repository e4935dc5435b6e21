"""Point2Skeleton: learned skeletal meshes from point clouds and meshes.

``core`` is bpy-free; ``blender`` is the Blender layer, imported only by the extension.
"""
