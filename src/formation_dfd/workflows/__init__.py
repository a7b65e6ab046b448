"""Each job of the command line as one Python function: compute, draw, write the folder.

A command (:mod:`formation_dfd.cli`) parses its options and calls one of these; tests,
notebooks and the paper's pipeline (:mod:`formation_dfd.report`) call them directly:

* ``run``: :func:`~formation_dfd.workflows.run.save_run`, a run's results folder;
* ``first_order``: :func:`~formation_dfd.workflows.first_order.run_first_order`, Sec. III.A;
* ``identify``: :func:`~formation_dfd.workflows.identify.identify`, Eq. (1) per vehicle;
* ``design``: :func:`~formation_dfd.workflows.design.design`, Prop. 1's observers;
* ``thresholds``: :func:`~formation_dfd.workflows.thresholds.calibrate_thresholds`, Sec. III.C;
* ``analyze``: :func:`~formation_dfd.workflows.analyze.analyze_campaign`, a campaign's figures.

This room sits above the analysis rooms and :mod:`formation_dfd.plots`, which is why a job
that writes figures lives here and not beside the computation it draws.
"""
