"""Each job of the command line as one Python function: compute, draw, write the folder.

A command (``formation_dfd.cli``) parses its options and calls one of these; tests, notebooks
and the paper's pipeline (``formation_dfd.report``) call them directly. This room sits above
the analysis rooms and ``plots``, which is why a job that writes figures lives here and not
beside the computation it draws.
"""
