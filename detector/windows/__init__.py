"""Windows over a frame: what a particle's window reads and the histograms built from it.

``sampling`` turns a frame into per-pixel bins once and places the pixels each window
samples; ``depth`` finds a window's foreground, centre depth and floor; ``histograms``
builds every window's colour, texture and depth histograms at once (the detector's hot
path)."""
