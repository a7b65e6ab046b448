"""A scenario written out as TOML: every key, its value, and its unit and meaning as a comment.

``formation-dfd show paper > my.toml`` gives a complete, commented starting point for a
scenario file, in which nothing is implicit. The comments are the ones beside each field in the
source (``mass: Real = 1.618  # kg, M``), read with :mod:`tokenize`, so the units written here
are the units the code documents and cannot drift from them.
"""

from __future__ import annotations

import dataclasses
import functools
import inspect
import io
import tokenize
from typing import Any

import tomlkit
from pydantic import BaseModel

from formation_dfd.faults.kinds import FAULT_KINDS
from formation_dfd.scenarios.schema import Scenario

_TOP_NOTES = {
    "name": "label of the run (summary.json, figures)",
    "description": "free text",
    "n_vehicles": "vehicles 1..n; vehicle 1 is the leader",
    "seed": "of the run's random numbers (sensor noise); same seed, same bits",
}


@functools.cache
def field_notes(cls: type) -> dict[str, str]:
    """The trailing comment of each field of a dataclass or pydantic model, by field name."""
    try:
        source = inspect.getsource(cls)
    except (OSError, TypeError):
        return {}
    notes: dict[str, str] = {}
    body_indent = None
    name = None
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.INDENT and body_indent is None:
            body_indent = len(tok.string)
        if tok.type == tokenize.NAME and tok.start[1] == body_indent and name is None:
            name = tok.string
        elif tok.type == tokenize.COMMENT and name is not None:
            notes.setdefault(name, tok.string.lstrip("#").strip())
        if tok.type == tokenize.NEWLINE:  # the end of a logical line, not a bracketed break
            name = None
    return notes


# Where a value's list of choices is too long for the comment beside its field.
_CHOICES = {
    ("Fault", "kind"): " | ".join(FAULT_KINDS) + " (Eqs. 2, 3, 28; user: from Python only)",
}


def _notes_of(model: Any) -> dict[str, str]:
    notes: dict[str, str] = {}
    for cls in reversed(type(model).__mro__):
        notes.update(field_notes(cls))
    for (cls_name, key), text in _CHOICES.items():
        if type(model).__name__ == cls_name:
            notes[key] = text
    return notes


def _field_names(model: Any) -> list[str]:
    if isinstance(model, BaseModel):
        return list(type(model).model_fields)
    return [f.name for f in dataclasses.fields(model)]


def _plain(value: Any) -> Any:
    """A value as TOML can hold it: tuples as arrays, nested records as inline tables."""
    if isinstance(value, BaseModel) or dataclasses.is_dataclass(value):
        table = tomlkit.inline_table()
        for name in _field_names(value):
            table[name] = _plain(getattr(value, name))
        return table
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        table = tomlkit.inline_table()
        for k, v in value.items():
            table[str(k)] = _plain(v)
        return table
    return value


def _table(model: Any) -> Any:
    table = tomlkit.table()
    notes = _notes_of(model)
    for name in _field_names(model):
        table.add(name, _item(getattr(model, name), notes.get(name)))
    return table


def _item(value: Any, note: str | None) -> Any:
    item = tomlkit.item(_plain(value))
    if note:
        item.comment(note)
    return item


def scenario_to_toml(scenario: Scenario) -> str:
    """The scenario as commented TOML that :func:`~formation_dfd.scenarios.load_scenario` reads
    back to an equal scenario (tested for every built-in one).

    Parameters
    ----------
    scenario : Scenario
        Any validated scenario.

    Returns
    -------
    str
        Every key written out, each with a comment giving its unit (SI, radians) and meaning.

    Examples
    --------
    >>> import formation_dfd as fd
    >>> text = fd.scenario_to_toml(fd.load_scenario("paper"))
    >>> text.startswith("# Scenario 'paper'")
    True
    >>> import tomllib
    >>> fd.scenario_from_dict(tomllib.loads(text)) == fd.load_scenario("paper")
    True
    """
    doc = tomlkit.document()
    doc.add(tomlkit.comment(f"Scenario {scenario.name!r}, every key written out (formation-dfd"))
    doc.add(tomlkit.comment("show). Units are SI and radians; docs/model.md says where each"))
    doc.add(tomlkit.comment("value comes from. Remove what you keep at its default."))
    notes = {**_notes_of(scenario), **_TOP_NOTES}
    sections = []  # tables and arrays of tables: after every plain key, as TOML requires
    for name in type(scenario).model_fields:
        value = getattr(scenario, name)
        if isinstance(value, BaseModel | list) or dataclasses.is_dataclass(value):
            sections.append(name)
        else:
            doc.add(name, _item(value, notes.get(name)))
    for name in sections:
        value = getattr(scenario, name)
        doc.add(tomlkit.nl())
        if isinstance(value, list):
            if not value:
                doc.add(tomlkit.comment(f"{name}: none (add [[{name}]] tables)"))
                continue
            array = tomlkit.aot()
            for item in value:
                array.append(_table(item))
            doc.add(name, array)
        else:
            doc.add(name, _table(value))
    return tomlkit.dumps(doc)
