"""Active object search: a robot finds a named object in a synthesised room, or says it is not there (``pfmf search``, ``pfmf/ObjectSearch-v0``; docs/results/search.md)."""
