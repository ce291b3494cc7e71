"""
The report of ``make mutation``: ``python benchmarks/mutation_report.py [--renumber] -o benchmarks/results/mutation``.

Reads mutmut's ``mutants/`` (an exit code per mutant, the mutated sources) and writes ``report.md`` and
``summary.json``: killed / tested per module, the survivors. ``<out>/equivalent.yml`` lists the mutants that cannot
change behaviour (``name: reason`` or ``name: {reason, mutation}``, its changed lines): mutmut renumbers a function's
mutants when its code changes, so an entry whose mutant changed is stale (and counted) until ``--renumber`` moves it
to the one mutant of its function with those lines, or drops it when no mutant makes them any more.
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


def read_mutants(mutants_dir: Path) -> tuple[dict[str, str], dict[str, str]]:
    """mutmut's ``mutant name -> status`` and ``mutant name -> its changed lines`` (its diff's ``+`` lines, stripped)."""
    statuses, changes = {}, {}
    for meta in sorted(mutants_dir.rglob("*.py.meta")):
        exit_codes = json.loads(meta.read_text()).get("exit_code_by_key", {})
        statuses.update({name: status_by_exit_code[code] for name, code in exit_codes.items()})
        module = ".".join(meta.with_suffix("").relative_to(mutants_dir).with_suffix("").parts)
        lines = meta.with_suffix("").read_text().splitlines()
        functions = {
            node.name: lines[node.lineno - 1 : node.end_lineno]
            for node in ast.walk(ast.parse("\n".join(lines)))
            if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef) and "__mutmut_" in node.name
        }
        for name, body in functions.items():
            base, _, number = name.rpartition("__mutmut_")
            if number != "orig" and base + "__mutmut_orig" in functions:
                original = [line.replace(base + "__mutmut_orig", "") for line in functions[base + "__mutmut_orig"]]
                diff = difflib.unified_diff(original, [line.replace(name, "") for line in body], lineterm="", n=0)
                changed = [line[1:].strip() for line in diff if line.startswith("+") and not line.startswith("+++")]
                changes[f"{module}.{name}"] = "\n".join(changed)
    return statuses, changes


def check_equivalent(listed: dict[str, Any], changes: dict[str, str]) -> tuple[dict[str, str], list[str]]:
    """The listed equivalent mutants (``name -> reason``), and the stale entries: their mutant's lines changed."""
    equivalent, stale = {}, []
    for name, entry in listed.items():
        if isinstance(entry, dict) and changes.get(name) != str(entry["mutation"]).strip():
            stale.append(name)
        else:
            equivalent[name] = str(entry["reason"] if isinstance(entry, dict) else entry)
    return equivalent, stale


def renumber_equivalent(listed: dict[str, Any], changes: dict[str, str]) -> tuple[dict[str, Any], dict[str, str | None]]:
    """
    ``listed`` with each stale entry moved to its mutant's new name (the one mutant of the same function, not listed
    itself, whose changed lines are the entry's ``mutation``), and the moves ``old -> new``. An entry whose mutation
    no mutant makes any more is dropped (``old -> None``); one with several candidates stays stale.
    """
    renumbered, moves = dict(listed), {}
    for name in check_equivalent(listed, changes)[1]:
        mutation = str(listed[name]["mutation"]).strip()
        function = name.rpartition("__mutmut_")[0] + "__mutmut_"  # its mutants: <function>__mutmut_<number>
        candidates = [other for other, changed in changes.items() if other.startswith(function) and changed == mutation]
        candidates = [other for other in candidates if other not in renumbered]
        if len(candidates) == 1:
            renumbered[candidates[0]] = renumbered.pop(name)
            moves[name] = candidates[0]
        elif mutation not in changes.values():
            del renumbered[name]  # that mutation is gone with the code it changed
            moves[name] = None
    return dict(sorted(renumbered.items())), moves


def summarise(statuses: dict[str, str], equivalent: dict[str, str]) -> dict[str, Any]:
    """Counts per module and in total; the score is killed / tested, equivalent mutants left out."""
    by_module: dict[str, Counter] = defaultdict(Counter)
    for mutant, status in statuses.items():
        by_module[mutant.split(".x_")[0].split(".xǁ")[0]]["equivalent" if mutant in equivalent else status] += 1

    def row(counts: Counter) -> dict[str, Any]:
        tested, killed = sum(counts[status] for status in TESTED), sum(counts[status] for status in KILLED)
        return {**counts, "tested": tested, "score": killed / tested if tested else None}

    total = sum(by_module.values(), Counter())
    return {"modules": {module: row(counts) for module, counts in sorted(by_module.items())}, "total": row(total)}


def write_report(mutants_dir: Path, out_dir: Path, renumber: bool = False) -> Path:
    """
    Write ``report.md`` and ``summary.json`` into ``out_dir``; returns the report's path.

    :param mutants_dir: mutmut's ``mutants/`` folder.
    :param out_dir: The output folder, with its ``equivalent.yml``.
    :param renumber: First move the stale entries of ``equivalent.yml`` (``renumber_equivalent``), printing each move.
    """
    statuses, changes = read_mutants(mutants_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    equivalent_file = out_dir / "equivalent.yml"
    text = equivalent_file.read_text() if equivalent_file.is_file() else ""
    listed = yaml.safe_load(text) or {}
    if renumber:
        listed, moves = renumber_equivalent(listed, changes)
        header = "".join(itertools.takewhile(lambda line: line.startswith("#"), text.splitlines(keepends=True)))
        equivalent_file.write_text(header + yaml.safe_dump(listed, allow_unicode=True, width=118))
        for old, new in moves.items():
            print(f"renumbered {old} -> {new}" if new else f"dropped {old}: no mutant makes its mutation any more")
    equivalent, stale = check_equivalent(listed, changes)
    summary = summarise(statuses, equivalent)
    (out_dir / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    columns = ("killed", "survived", "timeout", "no tests", "not checked", "equivalent")
    lines = [
        "# Mutation testing\n\nmutmut over `sb3_morl/capql/`, `sb3_morl/buffers/`, `sb3_morl/common/` against the fast suite"
        "\n(`[tool.mutmut]` in pyproject.toml). Score: killed / tested, equivalent mutants left out.\n",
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
    (out_dir / "report.md").write_text("\n".join(lines) + "\n")
    return out_dir / "report.md"


def main() -> None:
    """The command line: ``--mutants``, ``-o/--out``, ``--renumber``."""
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--mutants", type=Path, default=Path("mutants"), help="mutmut's folder (default: mutants)")
    parser.add_argument("-o", "--out", type=Path, default=Path("benchmarks/results/mutation"), help="output folder")
    parser.add_argument("--renumber", action="store_true", help="move stale equivalent entries to their mutant first")
    args = parser.parse_args()
    print(write_report(args.mutants, args.out, args.renumber))


if __name__ == "__main__":
    main()
