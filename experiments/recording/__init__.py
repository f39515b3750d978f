"""Rerun recordings of the detector and tracker.

``observer`` logs a run (the ``detector.observer.Observer`` protocol, rig frames, the
tracker) to an explicit recording stream; ``sinks`` opens that stream for ``--rrd`` /
``--connect``; ``blueprint`` is the viewer's default layout; ``world`` logs the fixed room;
``synthetic`` makes a consistent rig frame without MuJoCo; ``screenshot`` photographs a
recording in the headless web viewer.
"""
