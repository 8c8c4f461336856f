"""What every column of a results folder means, scenario by scenario.

Parameters are described by their docstrings (the string under each field of a scenario's ``Params`` and
of the tables it nests, such as ``RadioConfig``); metrics by the columns each scenario declares
(``metrics`` and ``robot_columns``, from ``runs/scenarios/columns.py`` where several share one). The pages
in ``docs/results/`` are generated from here (``make docs``, i.e. ``python -m runs.data_dictionary``), and
the tests check that they are current and that every column a run writes is described.
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import inspect
import itertools
import sys
import textwrap
import types
import typing
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ValidationError
from pydantic_core import PydanticUndefined

from radio.network import MESSAGE_COLUMNS
from runs.results import flatten, format_value
from runs.runner import RUN_COLUMNS
from runs.scenarios import SCENARIOS, get_scenario
from runs.scenarios.columns import MESSAGE, RUN, TRAJECTORY
from testbed.recording import TRAJECTORY_COLUMNS

DOCS = Path(__file__).resolve().parents[1] / "docs" / "results"


@dataclass(frozen=True)
class Column:
    name: str
    meaning: str
    default: str = ""
    values: str = ""


def attribute_docs(cls: type) -> dict[str, str]:
    """The string literal under each annotated field of ``cls`` and its bases, as one line."""
    docs: dict[str, str] = {}
    for klass in reversed(cls.__mro__):
        if klass is object or klass.__module__.startswith("pydantic"):
            continue
        try:
            body = ast.parse(textwrap.dedent(inspect.getsource(klass))).body[0].body
        except (OSError, TypeError):
            continue
        for field, doc in itertools.pairwise(body):
            if isinstance(field, ast.AnnAssign) and isinstance(field.target, ast.Name) \
                    and isinstance(doc, ast.Expr) and isinstance(doc.value, ast.Constant) \
                    and isinstance(doc.value.value, str):
                docs[field.target.id] = " ".join(inspect.cleandoc(doc.value.value).split())
    return docs


def _fields(cls: type) -> Iterator[tuple[str, Any, Any]]:
    """(name, annotation, default) of a pydantic model's or a dataclass's fields, in order."""
    if issubclass(cls, BaseModel):
        for name, f in cls.model_fields.items():
            default = f.get_default(call_default_factory=True) if f.default is not PydanticUndefined \
                or f.default_factory is not None else PydanticUndefined
            yield name, f.annotation, default
    else:
        hints = typing.get_type_hints(cls)
        for f in dataclasses.fields(cls):
            default = f.default if f.default is not dataclasses.MISSING else \
                f.default_factory() if f.default_factory is not dataclasses.MISSING else PydanticUndefined
            yield f.name, hints[f.name], default


def _table(annotation: Any) -> type | None:
    """The model or dataclass a field holds as a table (``RadioConfig | None`` holds ``RadioConfig``)."""
    for t in (annotation, *typing.get_args(annotation)):
        if isinstance(t, type) and (dataclasses.is_dataclass(t) or issubclass(t, BaseModel)):
            return t
    return None


def _values(annotation: Any) -> str:
    """What a field accepts, briefly: the choices of a ``Literal``, else the type's name."""
    if typing.get_origin(annotation) is Literal:
        return ", ".join(str(a) for a in typing.get_args(annotation))
    args = [a for a in typing.get_args(annotation) if a is not type(None)]
    if typing.get_origin(annotation) in (typing.Union, types.UnionType):
        return " or ".join(_values(a) for a in args) + (" or empty" if len(args) < len(typing.get_args(annotation))
                                                         else "")
    if isinstance(annotation, type) and not typing.get_args(annotation):
        return annotation.__name__
    return str(annotation).replace("typing.", "")


def _default(value: Any) -> str:
    if value is PydanticUndefined:
        return "(required)"
    if dataclasses.is_dataclass(value) or isinstance(value, BaseModel):
        return ""
    return format_value(list(value) if isinstance(value, tuple) else value) or "(empty)"


def parameter_columns(cls: type, prefix: str = "") -> list[Column]:
    """Every column a parameter model flattens into, nested tables as dotted names."""
    docs = attribute_docs(cls)
    columns = []
    for name, annotation, default in _fields(cls):
        table = _table(annotation)
        if table is None:
            columns.append(Column(prefix + name, docs.get(name, ""), _default(default), _values(annotation)))
            continue
        if default is None:  # the column of an absent table
            columns.append(Column(prefix + name, docs.get(name, ""), "(empty)", "a table"))
        elif docs.get(name):
            columns.append(Column(prefix + name, docs[name], "", "a table: the columns below"))
        columns.extend(parameter_columns(table, f"{prefix}{name}."))
    return columns


def result_columns(scenario_name: str) -> tuple[list[Column], list[Column], list[Column]]:
    """runs.csv's, params.csv's and robots.csv's columns of one scenario."""
    scenario = get_scenario(scenario_name)
    runs = [Column(name, RUN[name]) for name in RUN_COLUMNS]
    runs += [Column(name, meaning) for name, meaning in scenario.metrics.items()]
    try:  # the defaults as a run sees them (a profile resolved into ``radio``), where they all exist
        resolved = flatten(scenario.Params().model_dump(mode="json"))
    except ValidationError:
        resolved = {}
    params = [Column("run_id", RUN["run_id"])]
    params += [dataclasses.replace(c, default=_default(resolved[c.name])) if c.name in resolved else c
               for c in parameter_columns(scenario.Params)]
    robots = [Column("run_id", RUN["run_id"])] + [Column(n, m) for n, m in scenario.robot_columns.items()]
    return runs, params, robots


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _table_md(columns: list[Column], with_defaults: bool = False) -> list[str]:
    if with_defaults:
        lines = ["| column | default | values | meaning |", "|---|---|---|---|"]
        return lines + [f"| `{c.name}` | {_cell(c.default)} | {_cell(c.values)} | {_cell(c.meaning)} |"
                        for c in columns]
    return ["| column | meaning |", "|---|---|"] + [f"| `{c.name}` | {_cell(c.meaning)} |" for c in columns]


def page(scenario_name: str) -> str:
    """The Markdown page of one scenario's results."""
    scenario = get_scenario(scenario_name)
    runs, params, robots = result_columns(scenario_name)
    summary = inspect.getdoc(sys.modules[type(scenario).__module__]).split("\n\n")[0].replace("\n", " ")
    lines = [f"# Results of `{scenario_name}`", "",
             "<!-- generated by `make docs` (python -m runs.data_dictionary) from the code; do not edit -->", "",
             summary, "",
             "Read a folder with `runs.results.read_results(folder)`: it returns `runs` (runs.csv joined with "
             "the columns of params.csv it leaves out) and `robots`, with `run_id` as the string the per-run "
             "files are named by. Units are in the names (`_s`, `_m`, `_dbm`, `_rad`, `_px`).", "",
             "## runs.csv: one row per run", "",
             "After `status` come the parameters the experiment sets away from their defaults (swept or "
             "changed; decided over the whole experiment), then these metrics:", "",
             *_table_md(runs), "",
             "## params.csv: every parameter of every run", "",
             *_table_md(params, with_defaults=True), "",
             "## robots.csv: one row per run and robot", "",
             *_table_md(robots), ""]
    files = getattr(scenario, "files", {})
    if files:
        lines += ["## Other files", "", "| file | what it holds |", "|---|---|",
                  *(f"| `{name}` | {_cell(meaning)} |" for name, meaning in files.items()), ""]
    return "\n".join(lines)


def index_page() -> str:
    lines = ["# Results folders", "",
             "<!-- generated by `make docs` (python -m runs.data_dictionary) from the code; do not edit -->", "",
             "A results folder holds `experiment.toml` (the experiment as resolved), `manifest.json` (package "
             "versions, git commit, root seed, command line, and the sha256 of every file the runs loaded), "
             "`runs.csv`, `params.csv` and `robots.csv`, and where the experiment asks for them "
             "(`[record]`) one trajectory and one message log per run. Each scenario's columns:", "",
             *(f"- [`{name}`]({name}.md)" for name in SCENARIOS), "",
             "## trajectories/RUN.csv.gz: every robot's pose at `record.trajectory_rate_hz`", "",
             *_table_md([Column(n, TRAJECTORY[n]) for n in TRAJECTORY_COLUMNS]), "",
             "## messages/RUN.csv.gz: every frame at every receiver", "",
             *_table_md([Column(n, MESSAGE[n]) for n in MESSAGE_COLUMNS]), ""]
    return "\n".join(lines)


def pages() -> dict[str, str]:
    return {"README.md": index_page(), **{f"{name}.md": page(name) for name in SCENARIOS}}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m runs.data_dictionary",
                                     description="Write (or check) the results pages in docs/results/.")
    parser.add_argument("--check", action="store_true", help="exit 1 if a page is not what the code says")
    parser.add_argument("--out", type=Path, default=DOCS)
    args = parser.parse_args(argv)
    stale = []
    for name, text in pages().items():
        path = args.out / name
        if args.check:
            if not path.exists() or path.read_text() != text:
                stale.append(name)
        elif not path.exists() or path.read_text() != text:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
    if stale:
        print(f"stale pages in {args.out}: {', '.join(stale)}; run make docs", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
