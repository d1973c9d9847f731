"""Sphinx extension of hertzode's documentation: pages made from the code and the data.

* ``.. case-file-keys::`` -- the table of every case-file key, section by section, made
  from :data:`hertzode.io.cases.SCHEMA` (keys and types) and the commented example in
  the module docstring next to it (units and rules).  A key of the schema that the
  example does not document, or a key of the example that the schema does not know,
  stops the build: the table cannot drift from the code.
* ``.. measured-table:: NAME`` -- a table of measurements from ``docs/data/NAME.json``
  (written by ``python docs/record_measurements.py`` from the JSON of the benchmark
  scripts), with the machine, the date and the command that produced it.
* When the extension loads: one page per public module under ``docs/api/`` with an
  autosummary of the names its ``__all__`` exports, so the reference follows the
  public paths whatever submodule defines a name.
"""

from __future__ import annotations

import importlib
import json
import re
import shutil
import textwrap
from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList
from sphinx.errors import ExtensionError
from sphinx.util.nodes import nested_parse_with_titles

DOCS = Path(__file__).resolve().parent.parent
DATA = DOCS / "data"

#: the public modules of the API reference: (module, one-line description)
PUBLIC_MODULES = [
    ("hertzode", "The names most scripts need, loaded on first use"),
    ("hertzode.api", "Solve a case in memory or into an archive"),
    ("hertzode.model", "Configuration of a collision and its equations"),
    ("hertzode.model.damping", "Damped contacts, as LAMMPS computes them"),
    ("hertzode.integrate.reference", "The CVODE reference integrator"),
    ("hertzode.integrate.verlet", "The paper's fixed-step velocity Verlet"),
    ("hertzode.integrate.run", "Raw runs, sampling, interruption"),
    ("hertzode.integrate.event_files", "Long event tables kept in files"),
    ("hertzode.integrate.backends", 'The backends and what "auto" chooses'),
    ("hertzode.io.cases", "TOML case files"),
    ("hertzode.io.dataset", "The result Dataset layout"),
    ("hertzode.io.archive", "netCDF archives"),
    ("hertzode.io.lammps", "LAMMPS decks and dumps"),
    ("hertzode.studies.analysis", "Collision forces, waves and the paper's formulas"),
    ("hertzode.studies.verify", "Errors of a run against the reference"),
    ("hertzode.studies.audit", "Audits of archives"),
    ("hertzode.studies.paper", "The paper's study"),
    ("hertzode.studies.restitution", "Restitution against the impact speed"),
    ("hertzode.studies.benchmarks", "The published DEM impact tests and their answers"),
    ("hertzode.studies.sweep", "Parameter sweeps on Dask"),
    ("hertzode.studies.plot", "Figures"),
]


# ---------------------------------------------------------------------------- case keys


def _type_words(types: tuple) -> str:
    names = {int: "integer", float: "number", str: "string", bool: "boolean", list: "list"}
    words = [names[t] for t in types]
    if "number" in words and "integer" in words:
        words.remove("integer")
    if words[-1] == "list" and "number" in words:
        return "number or list of numbers"
    if words == ["list"]:
        return "list of numbers"
    return " or ".join(words)


def case_file_entries(doc: str) -> dict[str, dict]:
    """The commented example of a case file in ``doc``: section -> {"comment", "keys"},
    keys -> {"example", "comment", "optional"}; section "" is the top level."""
    lines = doc.split("::\n", 1)[1].split("\n\n", 1)[0]
    block = textwrap.dedent(lines).splitlines()
    entry = re.compile(r"^(#\s*)?([a-z_]+)\s*=\s*(.*?)\s*(?:#\s*(.*))?$")
    header = re.compile(r"^\[\[?([a-z_]+)\]\]?\s*(?:#\s*(.*))?$")
    sections: dict[str, dict] = {"": {"comment": "", "keys": {}}}
    current, last = "", None
    for line in block:
        if not line.strip():
            continue
        if line[0].isspace():  # a comment continuing the line above
            more = line.strip().lstrip("#").strip()
            target = last if last is not None else sections[current]
            target["comment"] = f"{target['comment']} {more}".strip()
            continue
        if m := header.match(line):
            current = m.group(1)
            sections[current] = {"comment": m.group(2) or "", "keys": {}}
            last = None
            continue
        if m := entry.match(line):
            last = {
                "example": m.group(3),
                "comment": m.group(4) or "",
                "optional": bool(m.group(1)),
            }
            sections[current]["keys"][m.group(2)] = last
            continue
        raise ExtensionError(f"hertzode.io.cases docstring: cannot read the line {line!r}")
    return sections


def case_key_rows(schema: dict, doc: str) -> dict[str, list[tuple[str, str, str, str]]]:
    """section -> rows (key, type, example, unit and rule); raises on any mismatch."""
    documented = case_file_entries(doc)
    problems = []
    for section, entries in documented.items():
        if section not in schema:
            problems.append(f"section [{section}] of the docstring is not in SCHEMA")
            continue
        problems += [
            f"`{key}` in [{section}] of the docstring is not in SCHEMA"
            for key in entries["keys"]
            if key not in schema[section]
        ]
    table: dict[str, list] = {}
    for section, keys in schema.items():
        entries = documented.get(section, {"keys": {}})["keys"]
        rows = []
        for key, types in keys.items():
            if key in entries:
                e = entries[key]
                rows.append((key, _type_words(types), e["example"], e["comment"]))
                continue
            host = [k for k, e in entries.items() if re.search(rf"\b{key}\b", e["comment"])]
            if not host:
                problems.append(f"`{key}` in [{section}] of SCHEMA is not documented")
                continue
            rows.append(
                (key, _type_words(types), "", f"see ``{host[0]}``: " + entries[host[0]]["comment"])
            )
        table[section] = rows
    if problems:
        raise ExtensionError("case-file keys: " + "; ".join(problems))
    return table


def _literal(text: str) -> str:
    return f"``{text}``" if text else ""


def _rule(text: str) -> str:
    # the docstring's comments are plain text: keep * and ` literal
    return (
        text.replace("\\", "\\\\").replace("*", "\\*").replace("`", "\\`").replace("\\`\\`", "``")
    )


class CaseFileKeys(Directive):
    """Every case-file key, its type, an example, its unit and its rule."""

    has_content = False

    def run(self):
        cases = importlib.import_module("hertzode.io.cases")
        rows = case_key_rows(cases.SCHEMA, cases.__doc__)
        documented = case_file_entries(cases.__doc__)
        out: list[str] = []
        for section, section_rows in rows.items():
            name = (
                "top level"
                if section == ""
                else ("[[impurity]]" if section == "impurity" else f"[{section}]")
            )
            out += [name, "~" * len(name), ""]
            note = documented.get(section, {}).get("comment", "")
            if note:
                note = note[0].upper() + note[1:]
                out += [_rule(note if note[-1] in ".:" else note + "."), ""]
            out += [".. list-table::", "   :header-rows: 1", "   :widths: 18 18 20 44", ""]
            out += ["   * - key", "     - type", "     - example", "     - unit and rule"]
            for key, types, example, rule in section_rows:
                out += [
                    f"   * - ``{key}``",
                    f"     - {types}",
                    f"     - {_literal(example)}",
                    f"     - {_rule(rule) if not rule.startswith('see ``') else rule}",
                ]
            out.append("")
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(self.state, StringList(out, source="hertzode.io.cases"), node)
        return node.children


# --------------------------------------------------------------------- measured tables


def _sci(x, digits=1) -> str:
    return "" if x is None else f"{x:.{digits}e}"


def _num(x, fmt="{:,}") -> str:
    return "" if x is None else fmt.format(x)


def _seconds(x) -> str:
    if x is None:
        return ""
    if x == float("inf"):
        return "over the limit"
    return f"{x:.3g}" if x >= 1 else f"{x:#.2g}" if x < 0.1 else f"{x:.3f}"


#: how the raw rows of each benchmark become a table: kind -> (header, row -> cells)
FORMATS = {
    "work_precision": (
        ["N", "method", "contact restarts", "rtol", "seconds", "rhs calls", "error (v0)"],
        lambda r: [
            str(r["N"]),
            r["method"],
            "yes" if r["restarts"] else "no",
            f"{r['rtol']:.0e}",
            _seconds(r["seconds"]),
            _num(r["rhs_calls"]),
            _sci(r["error"]),
        ],
    ),
    "clusters": (
        ["N", "backend", "solve (s)", "steps", "events", "CVODE memories", "vs the other (v0)"],
        lambda r: [
            str(r["n"]),
            r["backend"],
            _seconds(r["seconds"]),
            _num(r["steps"]),
            _num(r["events"]),
            _num(r["memories"]),
            _sci(r.get("dv_over_v0")),
        ],
    ),
    "verlet_speed": (
        ["N", "steps", "hertzode Verlet (s)", "LAMMPS loop (s)", "ratio"],
        lambda r: [
            str(r["N"]),
            _num(r["steps"]),
            _seconds(r["hertzode_seconds"]),
            _seconds(r.get("lammps_loop_seconds")),
            "" if r.get("ratio") is None else f"{r['ratio']:.3f}",
        ],
    ),
    "scaling": (
        ["N", "seconds", "steps", "us per step"],
        lambda r: [
            str(r["N"]),
            _seconds(r["seconds"]),
            _num(r["steps"]),
            f"{r['us_per_step']:.1f}",
        ],
    ),
}


def measured_table(name: str) -> tuple[list[str], list[list[str]], dict]:
    path = DATA / f"{name}.json"
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as err:
        raise ExtensionError(f"measured-table: cannot read {path}: {err}") from err
    kind = record.get("kind", "table")
    if kind == "table":
        return record["columns"], record["rows"], record
    header, cells = FORMATS[kind]
    return header, [cells(r) for r in record["rows"]], record


class MeasuredTable(Directive):
    """A table of ``docs/data/NAME.json`` with where, when and how it was measured."""

    required_arguments = 1
    has_content = False

    def run(self):
        header, rows, record = measured_table(self.arguments[0])
        out = [".. list-table::", "   :header-rows: 1", ""]
        for row in [header, *rows]:
            out.append(f"   * - {row[0] or ' '}")
            out += [f"     - {cell or ' '}" for cell in row[1:]]
        out.append("")
        where = record["machine"]
        out.append(
            f"*Measured on {where}, {record['date']}; command:* ``{record['command']}``"
            + (f". {record['note']}" if record.get("note") else "")
        )
        node = nodes.section()
        node.document = self.state.document
        nested_parse_with_titles(
            self.state, StringList(out, source=f"data/{self.arguments[0]}"), node
        )
        return node.children


# ------------------------------------------------------------------------ API reference


def _exports(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    names = [n for n in getattr(module, "__all__", []) if not n.startswith("_")]
    if not names:
        raise ExtensionError(f"{module_name} exports nothing (__all__)")
    return names


def write_api_pages(app) -> None:
    """docs/api/<module>.rst for every public module, from its ``__all__``."""
    folder = DOCS / "api"
    # autosummary writes the pages of the names afresh: none of a name no longer public
    shutil.rmtree(folder / "generated", ignore_errors=True)
    folder.mkdir(exist_ok=True)
    index = [
        ".. This file is written by docs/_ext/hertzode_docs.py: do not edit.",
        "",
        "API reference",
        "=============",
        "",
        "Every public name, by the module it is imported from.  The paths below are the",
        "stable ones: a name may be defined in a private submodule, but it is documented",
        "(and should be imported) where it is listed here.",
        "",
        ".. list-table::",
        "   :header-rows: 0",
        "",
    ]
    for name, what in PUBLIC_MODULES:
        index += [f"   * - :doc:`{name}`", f"     - {what}"]
    index += ["", ".. toctree::", "   :hidden:", ""] + [f"   {n}" for n, _ in PUBLIC_MODULES]
    _write(folder / "index.rst", "\n".join(index) + "\n")
    # A name exported by several public modules (hertzode.Case is hertzode.model.Case)
    # is documented once, at the public module nearest to where it is defined (the
    # longest prefix of its __module__), else the first that exports it; the others
    # link there.
    exporters: dict[int, list[str]] = {}
    objects: dict[tuple[str, str], object] = {}
    for name, _ in PUBLIC_MODULES:
        module = importlib.import_module(name)
        for export in _exports(name):
            obj = getattr(module, export)
            objects[name, export] = obj
            if not isinstance(obj, (int, float, str, bool)):
                exporters.setdefault(id(obj), []).append(name)

    def home(obj, default: str) -> str:
        found = exporters.get(id(obj), [default])
        where = getattr(obj, "__module__", None) or ""
        near = [m for m in found if where == m or where.startswith(m + ".")]
        return max(near, key=len) if near else found[0]

    pages: dict[str, tuple[list[str], list[str]]] = {}
    for name, _ in PUBLIC_MODULES:
        own, linked = [], []
        for export in _exports(name):
            obj = objects[name, export]
            at = home(obj, name)
            if at == name:
                own.append(export)
            else:
                linked.append(f"{at}.{export}")
        pages[name] = (own, linked)
    for name, _ in PUBLIC_MODULES:
        own, linked = pages[name]
        title = f"``{name}``"
        page = [
            ".. This file is written by docs/_ext/hertzode_docs.py: do not edit.",
            "",
            title,
            "=" * len(title),
            "",
            f".. automodule:: {name}",
            "   :no-members:",
            "",
            f".. currentmodule:: {name}",
            "",
        ]
        if own:
            page += [".. autosummary::", "   :toctree: generated", ""]
            page += [f"   {n}" for n in own] + [""]
        if linked:
            page += [
                f"Also exported by ``{name}``, documented where they are defined in the",
                "public API:",
                "",
                ".. currentmodule:: None",
                "",
                ".. autosummary::",
                "",
            ]
            page += [f"   ~{full}" for full in linked] + [""]
        _write(folder / f"{name}.rst", "\n".join(page) + "\n")


def _write(path: Path, text: str) -> None:
    # rewrite only on change, so that Sphinx does not rebuild unchanged pages
    if not path.exists() or path.read_text(encoding="utf-8") != text:
        path.write_text(text, encoding="utf-8")


#: ``|x|`` in a docstring is an absolute value, not a substitution (none are defined)
_BARS = re.compile(r"(?<![\\\w|])\|(?=[^\s|])([^|\n`]*?[^\s|\\])\|(?![\w|])")


def escape_absolute_values(app, what, name, obj, options, lines) -> None:
    """autodoc-process-docstring: ``|E - E(0)|`` is written as text, not as a reference."""
    lines[:] = [_BARS.sub(r"\\|\1\\|", line) for line in lines]


def setup(app):
    app.connect("autodoc-process-docstring", escape_absolute_values)
    app.add_directive("case-file-keys", CaseFileKeys)
    app.add_directive("measured-table", MeasuredTable)
    # before autosummary looks for its directives (it does on builder-inited)
    write_api_pages(app)
    return {"version": "1", "parallel_read_safe": True, "parallel_write_safe": True}
