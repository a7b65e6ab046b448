"""Fly a peer simulator's string and write its folder, with the figure of its paths."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from formation_dfd.peer.flight_files import WRITER, write_flight_files
from formation_dfd.peer.rotorpy_string import StringFlight, StringFlightResult, fly_string

__all__ = ["FIGURE_NAME", "fly_peer_string"]

FIGURE_NAME = "paths.png"


def fly_peer_string(
    flight: StringFlight,
    out: str | Path | None = None,
    figure: bool = True,
    progress: Callable[[float, float], None] | None = None,
) -> StringFlightResult:
    """Fly ``flight`` in RotorPy (:func:`formation_dfd.peer.rotorpy_string.fly_string`) and,
    given ``out``, write its folder whole (:mod:`formation_dfd.peer.flight_files`) with
    ``paths.png`` (:func:`formation_dfd.plots.peer_flight.plot_string_flight`) unless
    ``figure`` is False. The output folder is checked before the flight, so a flight is not
    flown for a folder that cannot be written."""
    from formation_dfd.results.folder import check_replaceable, staged_folder

    if out is not None:
        check_replaceable(out, WRITER, WRITER)
    result = fly_string(flight, progress=progress)
    if out is not None:
        with staged_folder(out, WRITER, WRITER) as tmp:
            write_flight_files(result, tmp)
            if figure:
                from formation_dfd.plots.canvas import save_png
                from formation_dfd.plots.peer_flight import plot_string_flight

                save_png(plot_string_flight(result), tmp / FIGURE_NAME)
    return result
