"""The reproduction report: its numbers against the paper's printed tables and against
checks independent of the functions that generated it, and the committed
docs/reproduction.md is the current output."""
import json
import pathlib
import re

from srms_core.model import paper_tables
from srms_core.api.reproduction import DYNAMICS_JSON, FIGURES, evidence, reproduction_markdown, write_report

DOCS = pathlib.Path(__file__).parents[1] / "docs" / "reproduction.md"


def _rows(md, first_cell_pattern):
    return [[c.strip() for c in line.strip("|").split("|")]
            for line in md.splitlines() if re.match(r"\| " + first_cell_pattern + r" \|", line)]


#: Half a unit of the report's 4th decimal [rad/s]: a printed omega is within it of the value
HALF_DIGIT = 5e-5
#: Regression check of the calibrated data set (msg_docs/dataset.md): the Table 1 entries the
#: full model reproduces ("agrees": within 1 % plus the paper's rounding), as calibrated
CALIBRATED = {("0-1-1", "free"), ("0-1-1", "fixed"), ("1-0-1", "free"), ("1-0-1", "fixed"),
              ("1-1-0", "fixed"), ("1-1-1", "fixed")}


def _case(arm, joints, base, theta=(90.0, 0.0, 0.0)):
    return arm.with_configuration(locked=tuple(c == "1" for c in joints.split("-")), base=base, theta_deg=theta)


def _full_printed(case, cell):
    """The printed full-model omega is the exact fundamental to its 4 decimals: the
    Wittrick-Williams count (independent of either root finder) steps from k (the near-zero
    modes) to k + 1 inside [printed - half a digit, printed + half a digit]."""
    from srms_core.exact.eigen import mode_count, n_near_zero
    w, k = float(cell), n_near_zero(case)
    return mode_count(case, w - HALF_DIGIT) == k and mode_count(case, w + HALF_DIGIT) == k + 1


def _paper_printed(case, cell):
    """The printed paper-model omega is a root of the paper's determinant (Eq. 4) to its 4
    decimals: the determinant changes sign inside that half-digit interval."""
    from srms_core.exact.paper_model import paper_determinant
    w = float(cell)
    det, _ = paper_determinant(case, [w - HALF_DIGIT, w + HALF_DIGIT])
    return det[0] * det[1] < 0


def _agrees(model, paper):
    """The report's rule, as its text states it: within 1 % of the printed value plus its rounding."""
    return "yes" if abs(model - paper) <= 0.01 * paper + paper_tables.ROUNDING else "no"


def test_report_numbers_against_the_paper_and_independent_checks(arm):
    """Every table of the report against the paper's printed values (paper_data, as printed)
    and against checks that do not use the functions that generated it: the exact model's
    digits certified by the eigenvalue count, the paper model's by a sign change of the
    paper's determinant, the differences and the 'agrees' column recomputed from the
    scalar solver; and the committed docs/reproduction.md is the current output."""
    from srms_core.exact.spectra import frequencies
    dynamics = json.loads((DOCS.parent / DYNAMICS_JSON).read_text())
    md = reproduction_markdown(arm, FIGURES, dynamics)
    rows = _rows(md, r"[01]-[01]-[01] \| (free|fixed)")
    assert [tuple(r[:2]) for r in rows] == [(j, b) for j in paper_tables.TABLE1 for b in ("free", "fixed")]
    agreed = set()
    for joints, base, paper, full, diff, agrees, pm, pdiff, pagrees in rows:
        ref = paper_tables.TABLE1[joints][base == "fixed"]
        assert paper == f"{ref:.2f}"
        case = _case(arm, joints, base)
        assert _full_printed(case, full) and _paper_printed(case, pm), (joints, base, full, pm)
        for w, d, a in ((frequencies(case, 1).omega[0], diff, agrees),
                        (frequencies(case, 1, "paper").omega[0], pdiff, pagrees)):
            assert d == f"{100 * (w / ref - 1):+.1f} %" and a == _agrees(w, ref)
        if agrees == "yes":
            agreed.add((joints, base))
    assert agreed == CALIBRATED
    sweeps = _rows(md, r"\d+ \| \d\.\d\d \| \d\.\d\d")
    expected = [("1-0-1", 1, a, v) for a, v in paper_tables.TABLE2.items()] + \
               [("1-1-0", 2, a, v) for a, v in paper_tables.TABLE3.items()]
    assert len(sweeps) == len(expected)
    for (angle, pdet, plag, full, _, pm, _, lag, lag_diff), (joints, which, a, (det, lag_ref)) in zip(sweeps, expected):
        assert float(angle) == a and (pdet, plag) == (f"{det:.2f}", f"{lag_ref:.2f}")
        theta = [90.0, 0.0, 0.0]
        theta[which] = a
        case = _case(arm, joints, "fixed", theta)
        assert _full_printed(case, full) and _paper_printed(case, pm), (joints, a, full, pm)
        # the reduced model with the modes of (90, 0, 0) equals the exact frequency to the
        # printed digits at every angle (the report's claim; achieved: all 8 equal)
        assert lag == full and lag_diff == f"{100 * (frequencies(case, 1).omega[0] / lag_ref - 1):+.1f} %"
    table4 = _rows(md, r"mode \d")
    assert [r[1:4] for r in table4] == [[f"{v:.0e}" for v in row] for row in paper_tables.TABLE4]
    interlacing = _rows(md, r"[01]-[01]-[01] \| \d+\.\d\d")
    assert len(interlacing) == len(paper_tables.TABLE1)
    for joints, pfree, pfixed, _, free, fixed, _ in interlacing:
        assert (pfree, pfixed) == tuple(f"{v:.2f}" for v in paper_tables.TABLE1[joints])
        assert _full_printed(_case(arm, joints, "free"), free) and _full_printed(_case(arm, joints, "fixed"), fixed)
        assert float(free) >= float(fixed)  # Rayleigh's theorem of constraint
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
