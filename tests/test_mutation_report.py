"""benchmarks/mutation_report.py on a synthetic mutants folder."""

import json

import pytest
import yaml

from tests.conftest import load_script


def test_mutation_report_scores_and_checks_the_equivalent_entries(tmp_path):
    pytest.importorskip("mutmut", reason="the mutation extra (make mutation) is not installed; CI installs it")
    mutation_report = load_script("mutation_report")
    package = tmp_path / "mutants" / "pkg"
    package.mkdir(parents=True)
    (package / "mod.py").write_text(
        "def x_f__mutmut_orig(a):\n    return a + 1\n\n"
        "def x_f__mutmut_1(a):\n    return a - 1\n\n"
        "def x_f__mutmut_2(a):\n    return a + 2\n\n"
        "def x_f__mutmut_3(a):\n    return a * 1\n"
    )
    # 1 killed, 2 survived, 3 survived (mutmut's exit codes)
    exit_codes = {"pkg.mod.x_f__mutmut_1": 1, "pkg.mod.x_f__mutmut_2": 0, "pkg.mod.x_f__mutmut_3": 0}
    (package / "mod.py.meta").write_text(json.dumps({"exit_code_by_key": exit_codes}))
    statuses, changes = mutation_report.read_mutants(tmp_path / "mutants")
    assert statuses == {
        "pkg.mod.x_f__mutmut_1": "killed",
        "pkg.mod.x_f__mutmut_2": "survived",
        "pkg.mod.x_f__mutmut_3": "survived",
    }
    assert changes == {"pkg.mod.x_f__mutmut_1": "return a - 1", "pkg.mod.x_f__mutmut_2": "return a + 2",
                       "pkg.mod.x_f__mutmut_3": "return a * 1"}  # fmt: skip
    out = tmp_path / "out"
    out.mkdir()
    listed = {
        "pkg.mod.x_f__mutmut_3": {"reason": "times one", "mutation": "return a * 1"},
        "pkg.mod.x_f__mutmut_2": {"reason": "listed for another mutant", "mutation": "return a + 0"},  # stale
    }
    (out / "equivalent.yml").write_text(yaml.safe_dump(listed))
    report = mutation_report.write_report(tmp_path / "mutants", out).read_text()
    summary = json.loads((out / "summary.json").read_text())
    # The stale entry's mutant counts as the survivor it is; the score is killed / (tested - equivalent)
    assert summary["total"]["killed"] == 1 and summary["total"]["survived"] == 1 and summary["total"]["equivalent"] == 1
    assert summary["total"]["score"] == pytest.approx(0.5)
    assert "## Stale equivalent entries (1): their mutant changed, check them again\n\n- `pkg.mod.x_f__mutmut_2`" in report
    assert "- `pkg.mod.x_f__mutmut_3`: times one" in report
    # --renumber: the stale entry's mutation is gone, so it is dropped and its mutant counts as the survivor it is
    report = mutation_report.write_report(tmp_path / "mutants", out, renumber=True).read_text()
    assert yaml.safe_load((out / "equivalent.yml").read_text()) == {"pkg.mod.x_f__mutmut_3": listed["pkg.mod.x_f__mutmut_3"]}
    assert "Stale equivalent entries" not in report and "- `pkg.mod.x_f__mutmut_2`\n" in report
    assert mutation_report.check_equivalent({"pkg.mod.x_f__mutmut_3": "plain reason"}, changes) == (
        {"pkg.mod.x_f__mutmut_3": "plain reason"},
        [],
    )


def test_mutation_report_renumbers_a_stale_entry_to_its_mutant(tmp_path):
    pytest.importorskip("mutmut", reason="the mutation extra (make mutation) is not installed; CI installs it")
    mutation_report = load_script("mutation_report")
    changes = {
        "pkg.mod.x_f__mutmut_1": "return a - 1",
        "pkg.mod.x_f__mutmut_2": "return a * 1",  # the listed mutant, renumbered from 1
        "pkg.mod.x_g__mutmut_2": "return a * 1",  # the same change in another function
        "pkg.mod.x_h__mutmut_1": "return b",  # two candidates: stays stale
        "pkg.mod.x_h__mutmut_2": "return b",
    }
    listed = {
        "pkg.mod.x_f__mutmut_1": {"reason": "times one", "mutation": "return a * 1"},
        "pkg.mod.x_h__mutmut_3": {"reason": "ambiguous", "mutation": "return b"},
        "pkg.mod.x_g__mutmut_2": "plain reason",
        "pkg.mod.x_g__mutmut_9": {"reason": "its code is gone", "mutation": "return c"},
    }
    renumbered, moves = mutation_report.renumber_equivalent(listed, changes)
    assert moves == {"pkg.mod.x_f__mutmut_1": "pkg.mod.x_f__mutmut_2", "pkg.mod.x_g__mutmut_9": None}
    assert renumbered == {
        "pkg.mod.x_f__mutmut_2": {"reason": "times one", "mutation": "return a * 1"},
        "pkg.mod.x_g__mutmut_2": "plain reason",
        "pkg.mod.x_h__mutmut_3": {"reason": "ambiguous", "mutation": "return b"},
    }
    assert mutation_report.check_equivalent(renumbered, changes)[1] == ["pkg.mod.x_h__mutmut_3"]
