"""Where the work items of an experiment run: in this process, a local process pool, or Ray.

``choice`` makes the executor a command asks for (``--executor``, ``--workers``); ``local``
and ``ray`` run the tasks; ``records`` keeps their results on disk, resumable;
``database_cache`` is the object database every stage's worker reads, once per process.
"""
