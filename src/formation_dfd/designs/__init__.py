"""The files a detector is given before a mission, read and written.

* ``design_file``: ``design.json`` (the observers per class of watched vehicle, γ, the
  certificate), loaded back bit for bit, exported to MATLAB; the packaged design;
* ``thresholds_file``: ``thresholds.json``, the calibrated thresholds per pair.
"""
