"""What a vehicle runs in flight to detect a faulty neighbour and recover (Secs. III.B-C, IV).

* ``observer``: the observer of Eq. (13) as data, its chain of Eqs. (13)-(15) as matrices;
* ``chain``: that chain discretised exactly for the loop's step (zero-order hold), and the
  state a detector starts in;
* ``thresholds``: the design classes and the paper's thresholds;
* ``detector``: the compiled step of every watcher (residue, rms window, alarm) and the
  re-link past a vehicle it alarms about (Fig. 5), built from small array functions
  (``chain_start``, ``chain_step``, ``window_push``, ``crossing``);
* ``pair``: :class:`~formation_dfd.onboard.pair.PairDetector`, one watcher's detector of one
  vehicle as a plain Python object calling those same compiled functions, sample by sample;
* ``stream``: :class:`~formation_dfd.onboard.stream.StreamingDetector`, one watcher's
  detectors fed its own and relative positions at whatever times they arrive (held on the
  loop's step, reordered within a horizon, a dropout held and restarted): the detector on
  telemetry, the same code again;
* ``plan_template``: the plan channel's fault-free mean residue along the plan, learnt from
  flight logs (:class:`~formation_dfd.onboard.plan_template.PlanTemplate`), which the stream's
  pairs subtract; the loop runs without one.

Nothing here loads a file, solves an LMI or knows a scenario: designs are read by
:mod:`formation_dfd.designs`, synthesised by :mod:`formation_dfd.synthesis`, and turned into
the loop's tables by :mod:`formation_dfd.simulation.detector_tables`.
"""
