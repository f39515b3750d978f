"""The detector and tracker: pure numpy/OpenCV, arrays in, arrays out.

Knows nothing of MuJoCo, rerun or files. Reads a Frame-like input (``colour`` (H, W, 3)
uint8 BGR, ``depth`` (H, W) float32 metres with NaN invalid, ``K`` (3, 3)) and object models.
"""
