"""Lighting sweeps: tracking while the light ramps (Figure 6), and detection at fixed levels.

``sequence`` is what is rendered (the stage, the paths, the lighting schedule);
``tracking`` runs every tracker over it and scores them; ``levels`` counts detections at
fixed light levels, one work item per level.
"""
