"""A campaign's analysis as a job: its stored runs analysed, drawn and written.

:func:`analyze_campaign` is what ``formation-dfd analyze`` (and ``campaign`` at its end) calls;
:func:`formation_dfd.campaigns.analysis.analyse_runs` computes the figures: false-alarm rates
with Clopper–Pearson intervals, detection probabilities and delays, ROC curves.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from formation_dfd.campaigns.analysis import (
    ANALYSIS_DIR,
    DB_NAME,
    DEFAULT_HORIZON_S,
    DEFAULT_TARGET_RATE,
    JSON_NAME,
    SUMMARY_NAME,
    WRITTEN_BY,
    analyse_runs,
    check_options,
    load_campaign,
    summary_markdown,
)
from formation_dfd.results.folder import check_replaceable, staged_folder
from formation_dfd.workflows.rules import analyze_rules, is_rules_folder

__all__ = ["FIGURES", "analyze_campaign"]
FIGURES = {
    "peak_ratios": "peak_ratios.png",
    "delays": "delays.png",
    "roc": "roc.png",
    "detection_vs_size": "detection_vs_size.png",
}


def analyze_campaign(
    folder: str | Path,
    target_rate: float | None = None,
    horizon_s: float | None = None,
    write: bool = True,
    figures: bool = True,
) -> dict[str, Any]:
    """Analyse the campaign in ``folder`` and write ``folder/analysis/`` (whole or not at all).

    A folder of ``formation-dfd rules`` is analysed too: each evaluation rule's thresholds,
    false alarms, delays and ROC recomputed from its stored runs
    (:func:`formation_dfd.workflows.rules.analyze_rules`).

    Parameters
    ----------
    folder : path
        A campaign folder (holding ``campaign.sqlite``), or a rules folder (``rules.json``).
    target_rate : float, optional
        False-alarm probability per run the chosen threshold scale must meet, 0 < P < 1
        (default :data:`~formation_dfd.campaigns.analysis.DEFAULT_TARGET_RATE`; a rules
        folder's own rate).
    horizon_s : float, optional
        ROC detection horizon after the fault, s (default
        :data:`~formation_dfd.campaigns.analysis.DEFAULT_HORIZON_S`; a rules folder's own).
    write : bool
        Write ``analysis/`` (``summary.md``, ``analysis.json``, the figures); else only return.
    figures : bool
        Draw the figures (Matplotlib) into the folder.

    Returns
    -------
    dict
        The analysis document (what ``analysis.json`` holds).

    Raises
    ------
    CampaignError
        ``folder`` is not a campaign folder, or an option is out of range.
    formation_dfd.results.folder.OutputFolderError
        ``folder/analysis`` cannot be written (an earlier one is left as it was).

    Examples
    --------
    >>> import formation_dfd as fd
    >>> doc = fd.analyze_campaign("campaign")  # doctest: +SKIP
    >>> fd.analyze_campaign("no-campaign-here")
    Traceback (most recent call last):
    ...
    formation_dfd.campaigns.analysis.CampaignError: no-campaign-here: no such folder; ...
    """

    if is_rules_folder(folder) and not (Path(folder) / DB_NAME).exists():
        return analyze_rules(folder, target_rate, horizon_s, write=write, figures=figures)
    target_rate = DEFAULT_TARGET_RATE if target_rate is None else target_rate
    horizon_s = DEFAULT_HORIZON_S if horizon_s is None else horizon_s
    check_options(target_rate, horizon_s)
    meta, runs = load_campaign(folder)
    out = Path(folder) / ANALYSIS_DIR
    if write:
        check_replaceable(out, SUMMARY_NAME, WRITTEN_BY)
    doc, samples = analyse_runs(runs, meta, target_rate=target_rate, horizon_s=horizon_s)
    if not write:
        return doc
    if figures:
        doc["figures"] = list(FIGURES.values())
    with staged_folder(out, SUMMARY_NAME, WRITTEN_BY) as tmp:
        (tmp / JSON_NAME).write_text(
            json.dumps(doc, indent=1, allow_nan=False) + "\n", encoding="utf-8"
        )
        (tmp / SUMMARY_NAME).write_text(summary_markdown(doc), encoding="utf-8")
        if figures:
            from formation_dfd.plots import campaign as plots

            plots.plot_peak_ratios(doc, samples, tmp / FIGURES["peak_ratios"])
            plots.plot_delays(doc, samples, tmp / FIGURES["delays"])
            plots.plot_roc(doc, tmp / FIGURES["roc"])
            plots.plot_detection_vs_size(doc, tmp / FIGURES["detection_vs_size"])
    return doc
