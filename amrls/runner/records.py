"""One concatenation for every records dataclass the runners return.

A runner's records (:class:`~amrls.runner.control.MazeRecords`,
:class:`~amrls.runner.control.ControlRecords`,
:class:`~amrls.runner.pursuit.PursuitRecords`) hold three kinds of field:

* per-run arrays (``steps``, ``cpu_seconds``, ``run_index``, ...): NumPy
  arrays whose first axis is the run;
* attachments of one batch, whose default is ``None`` (``state``, the learned
  values when ``keep_state`` is asked for, and ``layout``, which describes
  that state): they describe one batch's memory, not runs, so a concatenation
  has none;
* descriptions of what was run (``task``, ``success_steps``,
  ``cooperation``): the same for every batch of one condition.

So batches of runs of one condition — runs ``0..9``, then ``10..19``, on one
machine or several — recombine into the records of all of them, whatever
dataclass the runner returns, without a field list to keep in step with it.
"""

from __future__ import annotations

import dataclasses
from typing import Sequence, TypeVar

import numpy as np

R = TypeVar("R")


def concatenate_records(parts: Sequence[R]) -> R:
    """The records of every run of ``parts`` (batches of one condition), in order.

    Every NumPy-array field is concatenated along its first (run) axis; a field
    whose default is ``None`` becomes ``None``; every other field must be equal
    across ``parts`` and is kept. A ``ValueError`` names what does not fit: no
    parts, parts of different types, a part whose arrays disagree on its number
    of runs, or a description that differs between parts.
    """
    if not parts:
        raise ValueError("nothing to concatenate: give at least one records object")
    kind = type(parts[0])
    if not dataclasses.is_dataclass(kind):
        raise ValueError(f"records must be dataclass instances, got {kind.__name__}")
    if any(type(part) is not kind for part in parts):
        raise ValueError(f"cannot concatenate records of different types: "
                         f"{sorted({type(part).__name__ for part in parts})}")
    fields = dataclasses.fields(kind)
    per_run = [f.name for f in fields if isinstance(getattr(parts[0], f.name), np.ndarray)]
    if not per_run:
        raise ValueError(f"{kind.__name__} has no per-run array to concatenate")
    for k, part in enumerate(parts):
        lengths = {name: len(getattr(part, name)) for name in per_run}
        if len(set(lengths.values())) != 1:
            raise ValueError(f"part {k}: the per-run arrays disagree on the number of runs: {lengths}")
    values = {}
    for f in fields:
        if f.name in per_run:
            values[f.name] = np.concatenate([getattr(part, f.name) for part in parts])
        elif f.default is None:
            values[f.name] = None
        else:
            value = getattr(parts[0], f.name)
            if any(getattr(part, f.name) != value for part in parts[1:]):
                raise ValueError(f"cannot concatenate records whose {f.name!r} differs: "
                                 f"{[getattr(part, f.name) for part in parts]}")
            values[f.name] = value
    return kind(**values)
