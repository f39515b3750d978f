"""The experiments and the ``pfmf`` command line (``cli``, one module per command in
``commands``).

Packages: ``table1`` (the paper's protocol: scene set, runs, scoring), ``calibration`` (the
learning phase's thresholds and room banks), ``sweep`` (lighting sweeps: the rendered
sequence, tracking, fixed levels), ``recording`` (rerun logging), ``executor`` (where work
items run, their files on disk, the worker's database cache). Modules: ``scene_set`` (write
a scene set), ``learning`` (the learning phase), ``peers`` (other trackers), ``metrics``,
``report`` (Markdown), ``plots`` (figures), ``demo``, ``bench``, ``rgbd_folder``.
"""
