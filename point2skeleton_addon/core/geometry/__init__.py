"""Shared geometry: distances, nearest neighbours, farthest-point sampling and winding numbers."""
