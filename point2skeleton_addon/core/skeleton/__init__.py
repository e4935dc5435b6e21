"""The skeletal mesh: its type, the medial refinement, the links, the curves and the meshing."""
