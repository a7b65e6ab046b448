"""Flight logs in: the tidy telemetry table, checked row by row, fed to the streaming detectors.

* ``table``: :func:`~formation_dfd.telemetry.table.read_telemetry` reads the documented table
  (CSV or Parquet, one row per sample) and refuses, in one line naming the row, what cannot be
  a flight log; :func:`~formation_dfd.telemetry.table.feed` plays it into a
  :class:`~formation_dfd.onboard.stream.FleetDetector` in time order.
"""
