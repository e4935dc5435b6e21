"""The project's tests: ``tests/core`` (the bpy-free engine, plain pytest), ``tests/blender`` (the
extension zip installed into the bpy module) and ``tests/support`` (the shapes and helpers they
share with the tools)."""
