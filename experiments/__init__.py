"""Wiring: learning, Table 1, lighting sweeps, peers, benchmarks, reports, rerun logging and
the ``pfmf`` command line."""
