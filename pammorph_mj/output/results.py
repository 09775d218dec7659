"""Result objects that experiments return and the output writers consume.

An experiment computes an :class:`ExperimentResult`: named tables of equal-length columns,
figure descriptions that say which columns to plot, an optional 3-D scene, and a summary of
named figures. It knows nothing about files, rerun or matplotlib; :mod:`pammorph_mj.output.recording`
turns it into ``recording.rrd``, CSV files, PNG plots and ``summary.json``.

Column names carry their units (``time_s``, ``p_pa``, ``p_gauge_kpa``, ``strain``). A table with
a ``time_s`` column is a time series and goes onto rerun's ``sim_time`` timeline; any other table
is a curve (y against x) and goes into a 2-D view.
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np

from pammorph_mj.core.errors import ParameterError
from pammorph_mj.scene.frames import Scene

TIME = "time_s"


@dataclasses.dataclass
class Table:
    """Columns of equal length, written to ``<name>.csv`` (and ``<name>.parquet`` if asked).

    Attributes:
      name: file stem and rerun entity prefix; letters, digits, ``_`` and ``-``.
      columns: column name -> 1-D array, all of one length.
      parquet: also write ``<name>.parquet`` (a table users load into dataframes).
    """

    name: str
    columns: dict[str, np.ndarray]
    parquet: bool = False

    def __post_init__(self):
        if not self.name or not all(c.isalnum() or c in "_-" for c in self.name):
            raise ParameterError(f"table name {self.name!r} must be letters, digits, '_' or '-'")
        lengths = set()
        for key, col in list(self.columns.items()):
            arr = np.asarray(col)
            if arr.ndim != 1:
                raise ParameterError(f"table {self.name!r} column {key!r} must be 1-D, got {arr.shape}")
            self.columns[key] = arr
            lengths.add(arr.shape[0])
        if len(lengths) > 1:
            raise ParameterError(f"table {self.name!r} has columns of different lengths {sorted(lengths)}")

    @property
    def is_time_series(self) -> bool:
        return TIME in self.columns

    def __len__(self):
        return 0 if not self.columns else len(next(iter(self.columns.values())))


@dataclasses.dataclass(frozen=True)
class Line:
    """One plotted line: column ``y`` of table ``table`` against column ``x``."""

    table: str
    x: str
    y: str
    label: str = ""
    style: str = "-"  # a matplotlib format string; "o" for measured/thesis points


@dataclasses.dataclass(frozen=True)
class Panel:
    """One axes of a figure."""

    title: str
    xlabel: str
    ylabel: str
    lines: tuple[Line, ...]
    logx: bool = False
    logy: bool = False
    #: a categorical x axis: line x values are the indices 0..n-1 of these names
    categories: tuple[str, ...] = ()


@dataclasses.dataclass(frozen=True)
class Figure:
    """One PNG file ``<name>.png`` made of panels stacked in a grid of ``ncols`` columns."""

    name: str
    title: str
    panels: tuple[Panel, ...]
    ncols: int = 1




@dataclasses.dataclass
class ExperimentResult:
    """Everything an experiment computed.

    Attributes:
      experiment_id: the id of ``pammorph run ID``.
      tables: the data, one CSV each.
      figures: what to plot, one PNG each and one rerun view each.
      summary: named figures written to ``summary.json`` (JSON-serialisable after numpy
        scalars/arrays are converted by the writer).
      scene: optional 3-D scene for rerun.
      notes: remarks for users (how the results read against the thesis, what a figure means),
        written into ``summary.json`` under ``notes``.
      internal_notes: remarks on how the model computes them (numerics, equivalences checked),
        under ``internal_notes``.
      scene_caption: what the 3-D scene shows (which case: open or closed loop, which load or
        flight condition); the 3-D view's title.
      children: results of their own (name -> ExperimentResult), written by the CLI into
        sub-folders ``<out>/<name>/`` (cell-design's best designs run through cell-static).
    """

    experiment_id: str
    tables: list[Table]
    figures: list[Figure]
    summary: dict[str, Any]
    scene: Scene | None = None
    notes: list[str] = dataclasses.field(default_factory=list)
    children: dict[str, "ExperimentResult"] = dataclasses.field(default_factory=dict)
    internal_notes: list[str] = dataclasses.field(default_factory=list)
    scene_caption: str = ""

    def __post_init__(self):
        names = [t.name for t in self.tables]
        if len(set(names)) != len(names):
            raise ParameterError(f"duplicate table names in {self.experiment_id}: {names}")
        by_name = {t.name: t for t in self.tables}
        for fig in self.figures:
            for panel in fig.panels:
                for line in panel.lines:
                    table = by_name.get(line.table)
                    if table is None:
                        raise ParameterError(f"figure {fig.name!r} refers to unknown table {line.table!r}")
                    for col in (line.x, line.y):
                        if col not in table.columns:
                            raise ParameterError(
                                f"figure {fig.name!r} refers to unknown column {col!r} of table {line.table!r}")

    def table(self, name: str) -> Table:
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)
