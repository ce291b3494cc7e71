"""
The mutation-testing report of ``make mutation``: mutmut's results, killed / survived / timed out per module.

    make mutation                                   # mutmut run (hours on 2 cores), then this script
    python benchmarks/mutation_report.py -o benchmarks/results/mutation

Reads mutmut's per-file results (``mutants/**/*.py.meta``, one exit code per mutant) and writes ``report.md``
(the score, killed among the mutants that were tested and are not listed as equivalent, per module; the survivors
by name) and ``summary.json``. Mutants proven equivalent (they cannot change behaviour) are listed with their reason
in ``<out>/equivalent.yml`` and left out of the score: ``mutant name: reason``, or ``mutant name: {reason: ...,
mutation: ...}`` with the mutant's changed lines, which the report checks against the mutant of that name now: mutmut
numbers the mutants of a function anew when its code changes, so an entry whose mutant changed is reported as stale
(and counted) until it is checked again. ``--renumber`` moves a stale entry to the one mutant of the same function
whose changed lines are the entry's, drops an entry whose mutation no mutant makes any more, and prints each change
(check that a moved entry's reason still holds).
"""

import argparse
import ast
import difflib
import itertools
import json
from collections import Counter, defaultdict
from pathlib import Path
from typing import Any

import yaml
from mutmut.stats import status_by_exit_code

TESTED = ("killed", "survived", "timeout", "segfault", "suspicious", "caught by type check")
KILLED = ("killed", "timeout", "segfault", "caught by type check")  # a mutant the tests stopped, as mutmut counts it


def read_statuses(mutants_dir: Path) -> dict[str, str]:
    """``mutant name -> status`` from mutmut's ``.meta`` files."""
    statuses = {}
    for meta in sorted(mutants_dir.rglob("*.py.meta")):
        exit_codes = json.loads(meta.read_text()).get("exit_code_by_key", {})
        statuses.update({name: status_by_exit_code[code] for name, code in exit_codes.items()})
    return statuses


def mutant_changes(mutants_dir: Path) -> dict[str, str]:
    """
    ``mutant name -> its changed lines`` (the ``+`` lines of its diff against the original function, stripped, one per
    line), read from mutmut's mutated copies of the sources (``mutants/**/*.py``).
    """
    changes = {}
    for meta in sorted(mutants_dir.rglob("*.py.meta")):
        source = meta.with_suffix("")
        module = ".".join(source.relative_to(mutants_dir).with_suffix("").parts)
        lines = source.read_text().splitlines()
        functions = {
            node.name: lines[node.lineno - 1 : node.end_lineno]
            for node in ast.walk(ast.parse("\n".join(lines)))
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and "__mutmut_" in node.name
        }
        for name, body in functions.items():
            base, _, number = name.rpartition("__mutmut_")
            if number == "orig" or base + "__mutmut_orig" not in functions:
                continue
            original = [line.replace(base + "__mutmut_orig", "") for line in functions[base + "__mutmut_orig"]]
            mutated = [line.replace(name, "") for line in body]
            diff = difflib.unified_diff(original, mutated, lineterm="", n=0)
            changes[f"{module}.{name}"] = "\n".join(
                line[1:].strip() for line in diff if line.startswith("+") and not line.startswith("+++")
            )
    return changes


def check_equivalent(listed: dict[str, Any], changes: dict[str, str]) -> tuple[dict[str, str], list[str]]:
    """
    The equivalent mutants that still are the listed ones (``name -> reason``) and the stale entries: those whose
    ``mutation`` is no longer the changed lines of the mutant of that name.
    """
    equivalent, stale = {}, []
    for name, entry in listed.items():
        if isinstance(entry, dict):
            if changes.get(name) != str(entry["mutation"]).strip():
                stale.append(name)
                continue
            entry = entry["reason"]
        equivalent[name] = str(entry)
    return equivalent, stale


def renumber_equivalent(listed: dict[str, Any], changes: dict[str, str]) -> tuple[dict[str, Any], dict[str, str | None]]:
    """
    ``listed`` with each stale entry moved to the new name of its mutant, and the moves (``old -> new``): the one
    mutant of the same function, not listed itself, whose changed lines are the entry's ``mutation``. An entry whose
    mutation no mutant makes any more is dropped (``old -> None``); one with several candidates stays stale.
    """
    _, stale = check_equivalent(listed, changes)
    renumbered, moves = dict(listed), {}
    for name in stale:
        function = name.rpartition("__mutmut_")[0]
        mutation = str(listed[name]["mutation"]).strip()
        candidates = [
            other
            for other, changed in changes.items()
            if other.rpartition("__mutmut_")[0] == function and changed == mutation and other not in renumbered
        ]
        if len(candidates) == 1:
            renumbered[candidates[0]] = renumbered.pop(name)
            moves[name] = candidates[0]
        elif not any(changed == mutation for changed in changes.values()):
            del renumbered[name]  # that mutation is gone with the code it changed
            moves[name] = None
    return dict(sorted(renumbered.items())), moves


def summarise(statuses: dict[str, str], equivalent: dict[str, str]) -> dict[str, Any]:
    """Counts per module and overall; the score is killed / (tested - equivalent)."""
    by_module: dict[str, Counter] = defaultdict(Counter)
    for mutant, status in statuses.items():
        module = mutant.split(".x_")[0].split(".xǁ")[0]
        by_module[module]["equivalent" if mutant in equivalent else status] += 1
    rows = {}
    for module, counts in sorted(by_module.items()):
        tested = sum(counts[status] for status in TESTED)
        killed = sum(counts[status] for status in KILLED)
        rows[module] = {**counts, "tested": tested, "score": killed / tested if tested else None}
    total = Counter()
    for counts in by_module.values():
        total.update(counts)
    tested = sum(total[status] for status in TESTED)
    killed = sum(total[status] for status in KILLED)
    return {"modules": rows, "total": {**total, "tested": tested, "score": killed / tested if tested else None}}


def write_report(mutants_dir: Path, out_dir: Path, changes: dict[str, str] | None = None) -> Path:
    """
    Write ``report.md`` and ``summary.json`` into ``out_dir``; returns the report's path. ``changes``: the mutants'
    changed lines when already read (``mutant_changes``).
    """
    out_dir.mkdir(parents=True, exist_ok=True)
    equivalent_file = out_dir / "equivalent.yml"
    listed = yaml.safe_load(equivalent_file.read_text()) or {} if equivalent_file.is_file() else {}
    equivalent, stale = check_equivalent(listed, mutant_changes(mutants_dir) if changes is None else changes)
    statuses = read_statuses(mutants_dir)
    summary = summarise(statuses, equivalent)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    columns = ("killed", "survived", "timeout", "no tests", "not checked", "equivalent")
    lines = [
        "# Mutation testing",
        "",
        "mutmut over `sb3_morl/capql/`, `sb3_morl/buffers/`, `sb3_morl/common/` against the fast suite",
        "(`[tool.mutmut]` in pyproject.toml). Score: killed / tested, equivalent mutants left out.",
        "",
        "| module | " + " | ".join(columns) + " | score |",
        "| --- | " + " | ".join("---:" for _ in columns) + " | ---: |",
    ]
    for module, row in [*summary["modules"].items(), ("**total**", summary["total"])]:
        score = "" if row["score"] is None else f"{100 * row['score']:.1f}%"
        lines.append(f"| {module} | " + " | ".join(str(row.get(column, 0)) for column in columns) + f" | {score} |")
    survivors = sorted(name for name, status in statuses.items() if status == "survived" and name not in equivalent)
    lines += ["", f"## Survivors ({len(survivors)})", "", "See one with `mutmut show <name>`.", ""]
    lines += [f"- `{name}`" for name in survivors]
    if stale:
        lines += ["", f"## Stale equivalent entries ({len(stale)}): their mutant changed, check them again", ""]
        lines += [f"- `{name}`" for name in sorted(stale)]
    if equivalent:
        lines += ["", "## Equivalent mutants", ""] + [f"- `{name}`: {reason}" for name, reason in sorted(equivalent.items())]
    report = out_dir / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--mutants", default="mutants", help="mutmut's folder (default: mutants)")
    parser.add_argument("-o", "--out", default="benchmarks/results/mutation", help="output folder")
    parser.add_argument(
        "--renumber", action="store_true", help="move stale equivalent entries to their mutant's new number first"
    )
    args = parser.parse_args()
    changes = mutant_changes(Path(args.mutants))  # parses every mutated copy: read once
    if args.renumber:
        equivalent_file = Path(args.out) / "equivalent.yml"
        text = equivalent_file.read_text()
        header = "".join(itertools.takewhile(lambda line: line.startswith("#"), text.splitlines(keepends=True)))
        listed, moves = renumber_equivalent(yaml.safe_load(text) or {}, changes)
        equivalent_file.write_text(header + yaml.safe_dump(listed, allow_unicode=True, width=118))
        for old, new in moves.items():
            print(f"renumbered {old} -> {new}" if new else f"dropped {old}: no mutant makes its mutation any more")
    print(write_report(Path(args.mutants), Path(args.out), changes))


if __name__ == "__main__":
    main()
