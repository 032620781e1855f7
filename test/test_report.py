"""The reproduction report: numbers computed at generation, equal to the CLI's JSON,
and the committed docs/reproduction.md is the current output."""
import json
import pathlib
import re

from srms_core.api import table1_report
from srms_core.report import DYNAMICS_JSON, FIGURES, evidence, reproduction_markdown, write_report

DOCS = pathlib.Path(__file__).parents[1] / "docs" / "reproduction.md"


def _rows(md, first_cell_pattern):
    return [[c.strip() for c in line.strip("|").split("|")]
            for line in md.splitlines() if re.match(r"\| " + first_cell_pattern + r" \|", line)]


def test_report_tables_match_json_and_committed_doc(arm):
    dynamics = json.loads((DOCS.parent / DYNAMICS_JSON).read_text())
    md = reproduction_markdown(arm, FIGURES, dynamics)
    full, paper = table1_report("full", arm), table1_report("paper", arm)
    rows = _rows(md, r"[01]-[01]-[01] \| (free|fixed)")
    assert len(rows) == 16
    for row, rf, rp in zip(rows, full["table1"], paper["table1"]):
        assert row[:2] == [rf["joints"], rf["base"]]
        assert float(row[3]) == round(rf["omega_rad_s"], 4)
        assert float(row[6]) == round(rp["omega_rad_s"], 4)
    sweeps = _rows(md, r"\d+ \| \d\.\d\d \| \d\.\d\d")
    expected = full["table2"] + full["table3"]
    assert [float(r[3]) for r in sweeps] == [round(e["omega_det_rad_s"], 4) for e in expected]
    from srms_core.api import lagrange_report
    for r, e, joints, which in zip(sweeps, expected, ["1-0-1"] * 4 + ["1-1-0"] * 4, [1] * 4 + [2] * 4):
        theta = [90.0, 0.0, 0.0]
        theta[which] = float(r[0])
        lag = lagrange_report(arm.with_configuration(locked=tuple(c == "1" for c in joints.split("-"))),
                              theta_deg=theta)["omega_rad_s"][0]
        assert float(r[7]) == round(lag, 4)
    assert DOCS.read_text() == md, "docs/reproduction.md is stale: run python -m srms_core report --output docs"


def test_interlacing_evidence_holds(arm):
    for joints, (free, fixed) in evidence(arm)["free_minus_fixed"].items():
        assert free >= fixed, joints


def test_report_writes_figures(tmp_path, arm):
    """Generated as CI runs it; the figures need the `plots` extra (matplotlib)."""
    import pytest
    pytest.importorskip("matplotlib")
    path = write_report(tmp_path, arm)
    dynamics = json.loads((tmp_path / DYNAMICS_JSON).read_text())
    assert path.read_text() == reproduction_markdown(arm, FIGURES, dynamics)
    # the simulator's figures against the multibody reference, as committed beside the doc
    committed = json.loads((DOCS.parent / DYNAMICS_JSON).read_text())
    for name, c in committed.items():
        for key, value in c.items():
            assert dynamics[name][key] == pytest.approx(value, rel=1e-6, abs=1e-12), (name, key)
    for rel in FIGURES.values():
        png = tmp_path / rel
        assert png.stat().st_size > 10_000 and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
