"""Completion of partial scans: the gaps of a cloud closed before the refinement, and the fill as an output."""
