"""The output of an ensemble (:mod:`srms_core.api.ensemble`): its members file (CSV rows or
the JSON document ``srms.ensemble_members/1``, written in chunks through the sweep's writers),
the text table of its report and its figure (histograms; matplotlib, extra ``plots``)."""
from __future__ import annotations

import csv
import io
import json
import math
from typing import Mapping

import numpy as np

from ..studies.ensemble import RESULT_COLUMNS
from .plotting import available, pyplot
from .sweep_output import CsvOutput, JsonOutput
from .uncertainty import configuration_label, number_or_text

__all__ = ["MembersCsv", "MembersJson", "members_writer", "ensemble_text", "ensemble_figure", "MEMBERS_SCHEMA",
           "LOG_SPAN"]

#: Schema of the ``--output FILE.json`` members file
MEMBERS_SCHEMA = "srms.ensemble_members/1"
#: Span (max / min) above which a histogram's axis is logarithmic (a shaper's residuals
#: beside the unshaped nominal one span 4 decades)
LOG_SPAN = 100.0


class MembersCsv(CsvOutput):
    """The members of an ensemble as CSV rows (one per member)."""

    def rows(self, res, inputs, offset) -> str:
        lines = []
        for i in range(len(res["ok"])):
            vals = ["" if not math.isfinite(x) else repr(float(x)) for x in res["values"][i]]
            lines.append([res["text"][c][i] for c in inputs] + vals + [res["error"][i]])
        return _csv_text(lines)

    def read_results(self, n_inputs):
        with open(self.path, newline="", encoding="utf-8") as f:
            rows = list(csv.reader(f))[1:]
        return [([float(x) if x else math.nan for x in r[n_inputs:n_inputs + len(RESULT_COLUMNS)]], r[-1])
                for r in rows]


def _csv_text(rows) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


class MembersJson(JsonOutput):
    """The members of an ensemble as the JSON document ``srms.ensemble_members/1``."""

    def _head(self):
        return {"schema": MEMBERS_SCHEMA, "inputs": self.inputs_doc, "columns": self.columns}

    def rows(self, res, inputs, offset) -> str:
        out = []
        for i in range(len(res["ok"])):
            row = {"row": offset + i + 1}
            row.update((c, number_or_text(res["text"][c][i])) for c in inputs)
            row.update((c, float(v) if math.isfinite(v) else None) for c, v in zip(RESULT_COLUMNS, res["values"][i]))
            row["error"] = res["error"][i] or None
            out.append(("," if offset + i else "") + json.dumps(row) + "\n")
        return "".join(out)

    def read_results(self, n_inputs):
        with open(self.path, encoding="utf-8") as f:
            lines = f.read().split("\n")[1:]
        rows = [json.loads(ln.lstrip(",")) for ln in lines if ln and not ln.startswith("]")]
        return [([math.nan if r[c] is None else r[c] for c in RESULT_COLUMNS], r["error"] or "") for r in rows]


def members_writer(path, columns, doc):
    """The writer of an ensemble's members file by its ending (.csv or .json)."""
    path = str(path)
    if path.endswith(".csv"):
        return MembersCsv(path, columns)
    if path.endswith(".json"):
        return MembersJson(path, columns, doc)
    raise ValueError(f"--output must end in .csv or .json, got {path!r}")


def ensemble_text(report: Mapping) -> str:
    """Human-readable table of a :func:`run_ensemble` report."""
    i = report["inputs"]
    slew = next(f"--{k.replace('_', '-')} {i[k]}" for k in ("rate", "bang_bang", "smooth_bang_bang") if i[k])
    pct = [f"{p:g}" for p in i["percentiles"]]
    lines = [f"{i['draws']} draws x {i['configurations']} configuration(s), {slew}"
             + (f", shaper {i['shaper']}" if i["shaper"] else "")
             + f", residual over {i['settle_s']:g} s after the move",
             f"{'configuration':<28}{'quantity':<22}{'nominal':>11}{'unshaped':>11}{'mean':>11}"
             + "".join(f"{'p' + p:>11}" for p in pct)]
    for row in report["configurations"]:
        if row["error"]:
            lines.append(f"{configuration_label(row)[:27]:<28}{row['error']}")
            continue
        for k, c in enumerate(("peak_deflection_m", "residual_rms_m", "final_angle_deg")):
            d = row[c]
            nom = row.get("nominal", {}).get(c)
            un = row.get("unshaped_nominal", {}).get(c)
            lines.append(f"{configuration_label(row)[:27] if k == 0 else '':<28}{c:<22}{_g(nom)}{_g(un)}"
                         + (f"{_g(d['mean'])}" + "".join(_g(d["percentiles"][p]) for p in pct) if d else "  no member"))
        if row.get("residual_rms_over_unshaped_nominal"):
            r = row["residual_rms_over_unshaped_nominal"]
            lines.append(f"{'':<28}residual / unshaped nominal: " + ", ".join(f"p{p} {100 * r[p]:.3g} %" for p in pct))
    s = report["summary"]
    rate = f", {s['members_per_s']:.3g} members/s" if s.get("members_per_s") else ""
    lines.append(f"{s['members']} members ({s['resumed']} from an earlier run, {s['computed']} computed in "
                 f"{s.get('elapsed_s', 0.0):.1f} s{rate}), {s['errors']} bad")
    return "\n".join(lines)


def _g(x) -> str:
    return f"{'':>11}" if x is None else f"{x:11.4g}"


def ensemble_figure(report: Mapping, values: np.ndarray, path) -> None:
    """Histograms of the peak deflection and the residual RMS over the members of each
    configuration (``values`` (C, S, 5) of RESULT_COLUMNS), nominal values marked."""
    if not available():
        raise ValueError("--figure needs matplotlib: pip install 'srms_modal_ros[plots]'")
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    i = report["inputs"]
    fig.suptitle(f"{i['draws']} draws per configuration; shaper {i['shaper'] or 'none'}; line: nominal "
                 "(dotted: unshaped nominal)", fontsize=9)
    for ax, k, c in ((axes[0], 0, "peak_deflection_m"), (axes[1], 1, "residual_rms_m")):
        marks = [r[key][c] for r in report["configurations"] for key in ("nominal", "unshaped_nominal") if r.get(key)]
        every = np.concatenate([values[:, :, k][np.isfinite(values[:, :, k])], marks])
        log = len(every) > 1 and every.min() > 0 and every.max() > LOG_SPAN * every.min()  # a shaper's residuals
        if log:
            ax.set_xscale("log")
        for i, row in enumerate(report["configurations"]):
            x = values[i, :, k]
            x = x[np.isfinite(x)]
            if len(x):
                nb = min(40, max(5, len(x) // 5))
                ax.hist(x, bins=np.geomspace(x.min(), x.max() * 1.0001, nb + 1) if log and x.max() > x.min() else nb,
                        alpha=0.6, label=configuration_label(row), color=f"C{i % 10}")
            for key, style in (("nominal", "-"), ("unshaped_nominal", ":")):
                if row.get(key):
                    ax.axvline(row[key][c], color=f"C{i % 10}", ls=style, lw=1)
        ax.set_xlabel(c.replace("_m", " [m]"))
        ax.set_ylabel("members")
        ax.grid(alpha=0.3)
    if len(report["configurations"]) <= 8:
        axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)
