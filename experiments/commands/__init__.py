"""The ``pfmf`` subcommands: one module each, with ``HELP``, ``add_arguments`` and ``run``."""
