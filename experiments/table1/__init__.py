"""Table 1 of the paper: every scene x every database object x every method, scored.

``scenes`` reads a scene set (its complete scenes and their ground truth), ``protocol``
runs the queries (resumable, on any executor) and writes the outputs, ``scoring`` counts
the records against the ground truth.
"""
