"""Wiring: learning, Table 1, lighting sweeps, peers, benchmarks, reports, rerun logging and
the ``pfmf`` command line.

Importing the package (the ``pfmf`` command does, before numpy loads) keeps BLAS and OpenMP
on one thread unless the environment says otherwise: the detector's matrix products are
small, a process pool is the parallelism, and a fixed thread count keeps the float sums --
hence particles, detections and tables -- the same whatever the machine's core count and
``--workers`` (with 2 BLAS threads and 1 the traces of one query differed)."""

import os as _os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    _os.environ.setdefault(_var, "1")
