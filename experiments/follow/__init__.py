"""Closed-loop following: a robot head driven by what a tracker sees (``pfmf follow``, the
ActiveTrack-v0 Gymnasium environment)."""
