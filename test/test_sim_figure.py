"""simulate --figure (the run's history, drawn by api/figures.py) and the progress line (issue 21)."""
import io
import json

import numpy as np
import pytest

from srms_core import __main__ as cli
from srms_core.api import figures
from srms_core.cli import commands


class FakeTerminal(io.StringIO):
    def __init__(self, tty=True):
        super().__init__()
        self.tty = tty

    def isatty(self):
        return self.tty


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_simulate_figure_is_the_report_series(tmp_path, monkeypatch):
    pytest.importorskip("matplotlib")
    drawn = {}
    history = figures.simulation_history

    def spy(rep, path):
        drawn.update(history(rep, path))
        return drawn
    monkeypatch.setattr(figures, "simulation_history", spy)
    png, js = tmp_path / "run.png", tmp_path / "run.json"
    assert cli.main(["simulate", "--duration", "2", "--rate", "1:0.001:1", "--quiet",
                     "--output", str(js), "--figure", str(png)]) == 0
    image = pytest.importorskip("matplotlib.image").imread(png)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and image.ndim == 3 and image.shape[0] > 500
    rep = json.loads(js.read_text())
    t = np.array(rep["t"])
    tip, theta, rate = (np.array(rep[k]) for k in ("tip_deflection", "theta", "theta_dot"))
    want = {"payload-centre deflection [mm]": {"x (Shuttle axis)": 1e3 * tip[:, 0], "y": 1e3 * tip[:, 1],
                                               "magnitude": 1e3 * np.linalg.norm(tip[:, :2], axis=1)},
            "joint angle [deg]": {f"joint {j + 1}": np.degrees(theta[:, j]) for j in range(3)},
            "joint rate [deg/s]": {f"joint {j + 1}": np.degrees(rate[:, j]) for j in range(3)},
            "energy [J]": {"total energy": np.array(rep["energy"])}}
    assert set(drawn) == set(want)
    for panel, lines in want.items():
        assert set(drawn[panel]) == set(lines), panel
        for label, y in lines.items():
            x_drawn, y_drawn = drawn[panel][label]
            np.testing.assert_allclose(x_drawn, t)
            np.testing.assert_allclose(y_drawn, y, rtol=1e-12, atol=1e-15, err_msg=f"{panel}: {label}")


def test_simulate_figure_without_matplotlib_is_one_line(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(figures, "available", lambda: False)
    png = tmp_path / "run.png"
    assert cli.main(["simulate", "--duration", "2", "--rate", "1:0.001:1", "--figure", str(png)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "--figure" in err and "plots" in err and "matplotlib" in err
    assert not png.exists()


def test_progress_line_rate_and_eta():
    clock, term = FakeClock(), FakeTerminal()
    show = commands.progress_line(total=200.0, unit="sim s", stream=term, clock=clock)
    clock.now += 10.0
    show(0.25)                               # 50 sim s in 10 s; 30 s left
    line = term.getvalue()
    assert line.startswith("\r[##########..............................]  25.0 %")
    assert "5 sim s/s" in line and "ETA 0:30" in line and not line.endswith("\n")
    clock.now += 0.05
    show(0.26)                               # redrawn at most every 0.2 s
    assert term.getvalue() == line
    clock.now += 50.0
    show(1.0)                                # always drawn at the end, with a newline
    last = term.getvalue()[len(line):]
    assert "100.0 %" in last and "done in 1:00" in last and last.endswith("\n")


def test_progress_line_without_total_rate_in_percent():
    clock, term = FakeClock(), FakeTerminal()
    show = commands.progress_line(stream=term, clock=clock)
    show(0.0)                                # no rate yet: no division by zero
    assert "ETA" not in term.getvalue()
    clock.now += 4000.0
    show(0.5)
    assert "0.0125 %/s" in term.getvalue() and "ETA 1:06:40" in term.getvalue()


def test_progress_off_without_terminal_or_with_quiet(monkeypatch):
    assert commands.progress_line(stream=FakeTerminal(tty=False)) is None
    monkeypatch.setattr(commands.sys, "stderr", FakeTerminal())
    assert commands._progress_bar(type("A", (), {"quiet": False})()) is not None
    assert commands._progress_bar(type("A", (), {"quiet": True})()) is None


@pytest.mark.parametrize("command", ["simulate", "sweep", "ensemble", "report"])
def test_quiet_option(command):
    from srms_core.cli.parser import build_parser
    p = build_parser()
    required = {"simulate": ["--duration", "1"], "sweep": [], "ensemble": ["--samples", "2"],
                "report": ["--output", "x"]}[command]
    assert p.parse_args([command, *required, "--quiet"]).quiet
    assert not p.parse_args([command, *required]).quiet


def test_report_progress_over_its_parts(tmp_path, monkeypatch):
    from srms_core.api import reproduction
    monkeypatch.setattr(figures, "available", lambda: False)
    monkeypatch.setattr(reproduction, "dynamics_reference", lambda: None)
    monkeypatch.setattr(reproduction, "reproduction_markdown", lambda arm, made, summary: "# report\n")
    seen = []
    reproduction.write_report(tmp_path, progress=seen.append)
    assert seen == [0.5, 1.0]
