"""The campaign analysis' figures keep their text inside the figure (plots/campaign.py)."""

from __future__ import annotations

import pytest

from formation_dfd.plots import campaign as campaign_plots


def _roc_doc(kinds: list[str]) -> dict:
    """An analysis document with one condition and an ROC over three scales for ``kinds``."""
    point = {"rate": 0.5, "low": 0.1, "high": 0.9}
    return {
        "conditions": [{"id": "c0", "label": "all runs"}],
        "options": {"horizon_s": 5.0, "target_rate": 0.01},
        "roc": [
            {
                "condition": "c0",
                "runs": 8,
                "faults": 4,
                "scales": [0.5, 1.0, 3.0],
                "false_alarm": [point] * 3,
                "detection": {kind: [point] * 3 for kind in kinds},
                "chosen": {"scale": 3.0},
            }
        ],
    }


@pytest.mark.parametrize("kinds", [[], ["hardover"], ["hardover", "motor_off", "lock_in_place"]])
def test_roc_title_and_legend_lie_inside_the_figure(kinds, tmp_path, monkeypatch):
    # One panel is 4.8 in wide: the one-line title (6.6 in at 11 pt) and a three-column legend
    # ran past both edges of it and were cut (the gallery's campaign showed it).
    drawn = []
    save_png = campaign_plots.save_png

    def keep(fig, path):
        drawn.append(fig)
        return save_png(fig, path)

    monkeypatch.setattr(campaign_plots, "save_png", keep)
    campaign_plots.plot_roc(_roc_doc(kinds), tmp_path / "roc.png")
    (fig,) = drawn
    renderer = fig.canvas.get_renderer()
    box = fig.bbox
    assert fig.get_suptitle()
    for artist in [fig._suptitle, *fig.legends]:  # the title's Text has no public getter
        extent = artist.get_window_extent(renderer)
        # Half a pixel of slack: extents are rounded to the pixel grid.
        assert box.x0 - 0.5 <= extent.x0 and extent.x1 <= box.x1 + 0.5, artist
        assert box.y0 - 0.5 <= extent.y0 and extent.y1 <= box.y1 + 0.5, artist
