"""Hostile corpus (issue 21): the same kinds of hostile file on every option that reads a
file (``--params`` of every subcommand, ``--command-file``, ``--measured``, ``--study``,
``--from-calibration``, a resumed sweep/ensemble ``--output`` and its record, the
``--figure`` and written ``--output`` paths) and on the nodes' ``--params-file``; each
case run as its own process with a timeout and a memory bound, and classified:

ok              exit 2, exactly one stderr line naming the option or the file
                (or, for an output that is rightly continued, exit 0 and the file a
                fresh run writes, within the memory of a fresh run + 20 %)
bad-rows-exit-3 a study whose rows are bad: exit 3, the documented count line and the
                rows' errors naming the column (msg_docs/sweep.md)
exit-0          silent exit 0 on nonsense
hang            no answer within --timeout seconds (killed)
memory          peak RSS of the child above --rss-mb
traceback / internal-error / multi-line / unnamed (names neither file nor option) /
other-exit      (any other exit status)

Run: ``python bench/hostile_corpus.py [--jobs 1] [--only SUBSTRING] [--json FILE]``
(about 10 minutes on one core; it creates a temporary folder, 1 GiB sparse files and
FIFOs included, and removes it).  Exit status 1 when any case is not ok.
"""
import argparse
import concurrent.futures
import hashlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter, defaultdict

import yaml

PY = sys.executable
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MEASURED = os.path.join(ROOT, "srms_core", "data", "measured_table1.yaml")
ROS = "/**:\n  ros__parameters:\n"
SLEW = ["--rate", "1:0.01:1", "--settle", "1"]
ENS = ["ensemble", "--samples", "2", "--range", "link1.flexural_rigidity=3.9e6:4.1e6", *SLEW]  # not a study column
FIT = None  # the calibration report text, made once (main)

# -- the valid file of each format, and where a value goes in it ------------------------------------
BASE = {
    "params": lambda v="6.5": ROS + f"    link1: {{length: {v}}}\n",
    "measured": lambda v="0.17": "cases:\n  - {joints: 1-0-1, base: fixed, theta_deg: [90, 0, 0], mode: 1, "
                                 f"omega_rad_s: {v}}}\n",
    "study_csv": lambda v="100": f"theta2_deg,payload.mass\n10,{v}\n20,200\n",
    "study_yaml": lambda v="10": f"cases:\n  - {{theta2_deg: {v}}}\n  - {{theta2_deg: 20}}\n",
    "command_csv": lambda v="0.01": f"t,1.velocity\n0,0\n0.5,{v}\n1,0\n",
    "calib_json": lambda v=None: _calib(v, json.dumps),
    "calib_yaml": lambda v=None: _calib(v, yaml.safe_dump),
}
EXT = {"params": ".yaml", "measured": ".yaml", "study_csv": ".csv", "study_yaml": ".yaml", "command_csv": ".csv",
       "calib_json": ".json", "calib_yaml": ".yaml"}
YAMLISH = ("params", "measured", "study_yaml", "calib_yaml")
# another srms file where this one is expected
OTHER = {"params": "measured", "measured": "params", "study_csv": "command_csv", "command_csv": "study_csv",
         "study_yaml": "measured", "calib_json": "params_json", "calib_yaml": "params"}


def _calib(v, dump):
    doc = json.loads(FIT)
    if v is None:
        return dump(doc) if dump is json.dumps else dump(doc, sort_keys=False)
    doc["parameters"][0]["value"] = "@@V@@"
    text = dump(doc) if dump is json.dumps else dump(doc, sort_keys=False)
    return text.replace('"@@V@@"', v).replace("'@@V@@'", v)


def _bomb(levels=9):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    lines += [f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]" for i in range(1, levels)]
    return "\n".join(lines + [f"/**: {{ros__parameters: {{link1: {{length: *a{levels - 1}}}}}}}"]) + "\n"


def _value(fmt, kind):
    json_like = fmt == "calib_json"
    yaml_like = fmt in YAMLISH
    return {"huge_int": "9" * 400,
            "huge_float": "1.0e+400" if yaml_like else "1e400",
            "nan": "NaN" if json_like else ".nan" if yaml_like else "nan",
            "inf": "-Infinity" if json_like else "-.inf" if yaml_like else "-inf",
            "long_field": json.dumps("x" * 200_000) if json_like else "x" * 200_000}[kind]


INPUT_KINDS = ("fifo", "sparse_1g", "binary", "empty", "blank", "directory", "missing", "devzero_link",
               "non_utf8", "utf16", "deep", "alias_bomb", "huge_int", "huge_float", "nan", "inf",
               "long_field", "wrong_schema", "json_list", "json_scalar", "truncated")


def make_input(kind, fmt, d, name):
    """The hostile file ``kind`` of format ``fmt`` in folder ``d``; its path."""
    path = os.path.join(d, name + EXT[fmt])
    base = BASE[fmt]()
    if kind == "valid":  # the option's valid file: exit 0, and the memory a real run takes
        with open(path, "w") as f:
            f.write(base)
    elif kind == "fifo":
        os.mkfifo(path)
    elif kind == "sparse_1g":
        with open(path, "wb") as f:
            f.write(base.encode())
            f.truncate(1 << 30)
    elif kind == "directory":
        os.mkdir(path)
    elif kind == "missing":
        pass
    elif kind == "devzero_link":
        os.symlink("/dev/zero", path)
    else:
        data = {"binary": bytes(range(256)) * 64,
                "empty": b"",
                "blank": b"\n  \n\t\n",
                "non_utf8": (base.rstrip("\n") + "\n# caf\xe9\n").encode("latin-1"),  # 0xe9: not UTF-8
                "utf16": base.encode("utf-16"),
                "deep": ("[" * 200_000 + "]" * 200_000).encode() if fmt != "params" else
                        (ROS + "    link1: {length: " + "[" * 200_000 + "]" * 200_000 + "}\n").encode(),
                "alias_bomb": _bomb().encode(),
                "wrong_schema": (json.dumps(yaml.safe_load(BASE["params"]())) if OTHER[fmt] == "params_json"
                                 else BASE[OTHER[fmt]]()).encode(),
                "json_list": b"[1, 2, 3]\n",
                "json_scalar": b"42\n",
                "truncated": base[: len(base) // 2].encode(),
                }.get(kind)
        if data is None:
            data = BASE[fmt](_value(fmt, kind)).encode()
        with open(path, "wb") as f:
            f.write(data)
    return path


# -- the options ----------------------------------------------------------------------------------
def input_options(d):
    """(label, format, argv with {f} for the file) of every input file option."""
    p = "{f}"
    out = [(f"{cmd} --params", "params", argv) for cmd, argv in (
        ("frequencies", ["frequencies", "--params", p]),
        ("modes", ["modes", "--params", p]),
        ("table1", ["table1", "--params", p]),
        ("lagrange", ["lagrange", "--params", p]),
        ("simulate", ["simulate", "--duration", "1", "--params", p]),
        ("shape", ["shape", "--joint", "1", "--joints", "0-1-1", "--rate", "1:0.01:1", "--params", p]),
        ("calibrate", ["calibrate", "--measured", MEASURED, "--fit", "end_effector.length", "--params", p]),
        ("sweep", ["sweep", "--grid", "theta2_deg=0:10:2", "--params", p]),
        ("ensemble", ENS + ["--grid", "theta2_deg=0:10:2", "--params", p]),
        ("report", ["report", "--output", os.path.join(d, "rep"), "--params", p]),
        ("urdf", ["urdf", "--params", p]))]
    fit = os.path.join(d, "fit.json")
    out += [("simulate --command-file", "command_csv", ["simulate", "--duration", "1", "--command-file", p]),
            ("calibrate --measured", "measured", ["calibrate", "--measured", p, "--fit", "end_effector.length"]),
            ("sweep --study (csv)", "study_csv", ["sweep", "--study", p]),
            ("sweep --study (yaml)", "study_yaml", ["sweep", "--study", p]),
            ("ensemble --study", "study_csv", ENS + ["--study", p]),
            ("sweep --from-calibration (json)", "calib_json", ["sweep", "--samples", "3", "--from-calibration", p]),
            ("sweep --from-calibration (yaml)", "calib_yaml", ["sweep", "--samples", "3", "--from-calibration", p]),
            ("shape --from-calibration", "calib_json", ["shape", "--joint", "1", "--joints", "0-1-1", "--rate",
                                                        "1:0.01:1", "--from-calibration", p]),
            ("ensemble --from-calibration", "calib_json", ["ensemble", "--samples", "2", *SLEW,
                                                           "--from-calibration", p])]
    del fit
    return out


RESUMED = {  # label -> (argv without --output, the other run's argv, extension)
    "sweep --output (csv, resumed)": (["sweep", "--grid", "theta2_deg=0:10:3", "--chunk-size", "1"],
                                      ["sweep", "--grid", "theta2_deg=0:10:4"], ".csv"),
    "sweep --output (json, resumed)": (["sweep", "--grid", "theta2_deg=0:10:3", "--chunk-size", "1"],
                                       ["sweep", "--grid", "theta2_deg=0:10:4"], ".json"),
    "ensemble --output (csv, resumed)": (ENS + ["--chunk-size", "1"], ENS + ["--seed", "1"], ".csv"),
    "ensemble --output (json, resumed)": (ENS + ["--chunk-size", "1"], ENS + ["--seed", "1"], ".json"),
}
RESUMED_KINDS = ("fifo", "directory", "devzero_link", "sparse_1g", "binary", "other_run", "torn_last_line",
                 "tampered_header", "tampered_row", "record_missing", "record_rows", "record_bytes_huge",
                 "record_fifo", "record_sparse_1g", "record_deep", "record_binary", "record_list",
                 "record_directory", "record_huge_int")

WRITTEN = {  # label -> argv with {f} (files written, not read: a FIFO, a folder, a missing folder)
    "simulate --figure": ["simulate", "--duration", "0.5", "--figure", "{f}"],
    "sweep --figure": ["sweep", "--samples", "3", "--from-calibration", "{fit}", "--figure", "{f}"],
    "shape --figure": ["shape", "--joint", "1", "--joints", "0-1-1", "--rate", "1:0.01:1", "--figure", "{f}"],
    "ensemble --figure": ENS + ["--figure", "{f}"],
    "simulate --output": ["simulate", "--duration", "0.5", "--output", "{f}"],
    "shape --output": ["shape", "--joint", "1", "--joints", "0-1-1", "--rate", "1:0.01:1", "--output", "{f}"],
    "calibrate --output": ["calibrate", "--measured", MEASURED, "--fit", "end_effector.length", "--output", "{f}"],
    "urdf --output": ["urdf", "--output", "{f}"],
    "report --output": ["report", "--output", "{f}"],
}
WRITTEN_KINDS = ("fifo", "directory", "missing_folder")
FOLDER_KINDS = ("fifo", "regular_file")  # report --output is a folder (made when missing)
NODES = ("srms_sim_node", "srms_modal_node")


# -- running and classifying ----------------------------------------------------------------------
def run(argv, timeout, env=None):
    """(exit code or None on timeout, stderr text, wall s, peak RSS MB of the child)."""
    with tempfile.TemporaryFile() as err:
        t0 = time.monotonic()
        p = subprocess.Popen(argv, stdout=subprocess.DEVNULL, stderr=err, stdin=subprocess.DEVNULL,
                             env=env, start_new_session=True)
        while True:
            pid, status, usage = os.wait4(p.pid, os.WNOHANG)
            if pid:
                rc = os.waitstatus_to_exitcode(status)
                break
            if time.monotonic() - t0 > timeout:
                os.killpg(p.pid, signal.SIGKILL)
                _, status, usage = os.wait4(p.pid, 0)
                rc = None
                break
            time.sleep(0.05)
        p.returncode = rc if rc is not None else -9
        err.seek(0)
        return rc, err.read().decode("utf-8", "replace"), time.monotonic() - t0, usage.ru_maxrss / 1024


def classify(rc, err, mb, names, rss_mb, accepted=None, fresh_mb=0.0):
    """The category of one case.  A case that does real work (an output rightly continued,
    ``accepted``; a study whose good rows are computed, exit 3) may take the memory of a
    valid run of the same option (``fresh_mb``) + 20 %; any other one ``rss_mb``."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    if rc is None:
        return "hang"
    if "Traceback" in err:
        cat = "traceback"
    elif "internal error" in err:
        cat = "internal-error"
    elif rc == 0:
        cat = "ok" if accepted is not None and accepted() else "exit-0"
    elif rc == 3 and lines and " row(s) bad, not computed" in lines[0] and \
            all(ln.startswith("  row ") and "column" in ln for ln in lines[1:]):
        cat = "bad-rows-exit-3"
    elif rc != 2:
        cat = "other-exit"
    elif len(lines) != 1:
        cat = "multi-line"
    elif not any(n in lines[0] for n in names):
        cat = "unnamed"
    else:
        cat = "ok"
    working = cat == "bad-rows-exit-3" or (cat == "ok" and rc == 0)
    if mb > (max(rss_mb, 1.2 * fresh_mb) if working else rss_mb):
        return "memory"
    return cat


def cli(argv):
    return [PY, "-m", "srms_core", *argv]


def input_cases(d):
    cases = []
    for label, fmt, argv in input_options(d):
        for kind in (() if label.startswith("report") else ("valid",)) + INPUT_KINDS:  # a report: minutes
            if kind == "alias_bomb" and fmt not in YAMLISH:
                continue
            sub = os.path.join(d, f"in{len(cases)}")
            os.mkdir(sub)
            f = make_input(kind, fmt, sub, kind)
            option = argv[argv.index("{f}") - 1]
            cases.append({"option": label, "kind": kind, "argv": cli([a.replace("{f}", f) for a in argv]),
                          "names": [f, option], "accepted": (lambda: True) if kind == "valid" else None})
    return cases


def node_cases(d):
    cases = []
    for node in NODES:
        for kind in INPUT_KINDS:
            sub = os.path.join(d, f"node{len(cases)}")
            os.mkdir(sub)
            f = make_input(kind, "params", sub, kind)
            exe = os.path.join(os.path.dirname(PY), node)
            cases.append({"option": f"{node} --params-file", "kind": kind, "names": [f, "--params-file"],
                          "argv": [exe, "--ros-args", "--params-file", f], "ros": True})
    return cases


def written_cases(d):
    cases = []
    for label, argv in WRITTEN.items():
        for kind in FOLDER_KINDS if label.startswith("report") else WRITTEN_KINDS:
            sub = os.path.join(d, f"w{len(cases)}")
            os.mkdir(sub)
            f = os.path.join(sub, "out" + (".png" if "figure" in label else ".csv" if "simulate" in label else
                                           ".yaml"))
            if kind == "fifo":
                os.mkfifo(f)
            elif kind == "directory":
                os.mkdir(f)
            elif kind == "regular_file":
                open(f, "w").close()
            else:
                f = os.path.join(sub, "no_such_folder", os.path.basename(f))
            args = [a.replace("{f}", f).replace("{fit}", os.path.join(d, "fit.json")) for a in argv]
            option = "--figure" if "figure" in label else "--output"
            cases.append({"option": label, "kind": kind, "argv": cli(args), "names": [f, option]})
    return cases


def _record(path):
    with open(path + ".resume.json") as f:
        return json.load(f)


def _write_record(path, rec):
    with open(path + ".resume.json", "w") as f:
        json.dump(rec, f)


def resumed_cases(d, timeout):
    """Each resumed output: a reference run (the file a fresh run writes) and the hostile
    outputs beside it; the torn last line must be continued to the reference."""
    cases = []
    for label, (argv, other, ext) in RESUMED.items():
        ref = os.path.join(d, f"ref{len(cases)}{ext}")
        rc, err, _, fresh_mb = run(cli(argv + ["--output", ref]), 10 * timeout)
        if rc != 0:
            raise SystemExit(f"reference run failed: {label}: {err[-400:]}")
        for kind in RESUMED_KINDS:
            sub = os.path.join(d, f"r{len(cases)}")
            os.mkdir(sub)
            f = os.path.join(sub, "out" + ext)
            _make_resumed(kind, f, ref, other, timeout)
            accepted = None
            if kind == "torn_last_line":
                accepted = (lambda f=f, ref=ref: _rows(f) == _rows(ref))
            cases.append({"option": label, "kind": kind, "argv": cli(argv + ["--output", f]),
                          "names": [f, "--output"], "accepted": accepted, "fresh_mb": fresh_mb if accepted else 0})
    return cases


def _rows(path):
    """The rows of an output (a JSON file's summary line, with its timings, left out)."""
    with open(path, encoding="utf-8") as f:
        return [ln for ln in f.read().splitlines() if not ln.startswith("], \"summary\"")]


def _make_resumed(kind, f, ref, other, timeout):
    if kind == "fifo":
        os.mkfifo(f)
        return
    if kind == "directory":
        os.mkdir(f)
        return
    if kind == "devzero_link":
        os.symlink("/dev/zero", f)
        return
    if kind in ("sparse_1g", "binary"):
        with open(f, "wb") as out:
            out.write(bytes(range(256)) * 64) if kind == "binary" else out.truncate(1 << 30)
        return
    if kind == "other_run":
        rc, err, _, _ = run(cli(other + ["--output", f]), 10 * timeout)
        assert rc == 0, err
        return
    shutil.copy(ref, f)
    shutil.copy(ref + ".resume.json", f + ".resume.json")
    rec = _record(f)
    data = open(f, "rb").read()
    if kind == "torn_last_line":  # a kill after the first row's chunk, in the middle of the second's
        lines = data.split(b"\n")
        keep = b"\n".join(lines[:2]) + b"\n"
        with open(f, "wb") as out:
            out.write(keep + lines[2][: len(lines[2]) // 2])
        rec.update(rows=1, bytes=len(keep), bytes_sha256=hashlib.sha256(keep).hexdigest())
        _write_record(f, rec)
    elif kind == "tampered_header":
        with open(f, "wb") as out:
            out.write(data.replace(b"theta2_deg", b"theta3_deg", 1))
    elif kind == "tampered_row":
        lines = data.split(b"\n")
        lines[2] = lines[2].replace(b"1-1-1", b"1-0-1", 1)
        with open(f, "wb") as out:
            out.write(b"\n".join(lines))
    elif kind == "record_missing":
        os.unlink(f + ".resume.json")
    elif kind == "record_rows":
        rec["rows"] += 5
        _write_record(f, rec)
    elif kind == "record_bytes_huge":
        rec["bytes"] = 10**30
        _write_record(f, rec)
    elif kind == "record_huge_int":
        with open(f + ".resume.json", "w") as out:
            out.write(json.dumps(rec).replace(f'"rows": {rec["rows"]}', '"rows": ' + "9" * 5000))
    else:
        r = f + ".resume.json"
        os.unlink(r)
        if kind == "record_fifo":
            os.mkfifo(r)
        elif kind == "record_directory":
            os.mkdir(r)
        else:
            with open(r, "wb") as out:
                if kind == "record_sparse_1g":
                    out.truncate(1 << 30)
                else:
                    out.write({"record_deep": b"[" * 200_000 + b"]" * 200_000,
                               "record_binary": bytes(range(256)) * 16, "record_list": b"[1, 2]"}[kind])


def run_case(case, timeout, rss_mb):
    env = os.environ.copy()
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    if case.get("ros"):
        env.update(ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST", ROS_DOMAIN_ID=env.get("ROS_DOMAIN_ID", "151"),
                   ROS_LOG_DIR=tempfile.mkdtemp(), RCUTILS_LOGGING_USE_STDOUT="0")
    rc, err, seconds, mb = run(case["argv"], timeout, env)
    if case.get("ros"):
        shutil.rmtree(env["ROS_LOG_DIR"], ignore_errors=True)
    fresh = math.inf if case["kind"] == "valid" else case.get("fresh_mb", 0.0)  # a valid run is the reference
    cat = classify(rc, err, mb, case["names"], rss_mb, case.get("accepted"), fresh)
    first = next((ln for ln in err.splitlines() if ln.strip()), "")
    if cat not in ("ok", "bad-rows-exit-3"):  # as they come: a long run shows its findings early
        print(f"{cat:>15}  {case['option']} [{case['kind']}] exit {rc}, {mb:.0f} MB, {seconds:.1f} s: "
              f"{first[:200]}", flush=True)
    return {"option": case["option"], "kind": case["kind"], "category": cat, "exit": rc, "seconds": round(seconds, 2),
            "rss_mb": round(mb, 1), "stderr_first_line": first[:300], "stderr_lines": len(err.splitlines())}


CATEGORIES = ("ok", "bad-rows-exit-3", "exit-0", "hang", "memory", "traceback", "internal-error", "multi-line",
              "unnamed", "other-exit")


def table(results):
    by = defaultdict(Counter)
    for r in results:
        by[r["option"]][r["category"]] += 1
    used = [c for c in CATEGORIES if any(by[o][c] for o in by)]
    width = max(len(o) for o in by) + 2
    lines = [f"{'option':<{width}}" + "".join(f"{c:>16}" for c in used) + f"{'cases':>8}"]
    for o in by:
        lines.append(f"{o:<{width}}" + "".join(f"{by[o][c]:>16}" for c in used) + f"{sum(by[o].values()):>8}")
    total = Counter(r["category"] for r in results)
    lines.append(f"{'total':<{width}}" + "".join(f"{total[c]:>16}" for c in used) + f"{len(results):>8}")
    return "\n".join(lines)


def main(argv=None):
    global FIT
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--jobs", type=int, default=1, choices=(1, 2), help="cases run at once (default: 1)")
    ap.add_argument("--timeout", type=float, default=20.0, help="seconds per case (default: 20)")
    ap.add_argument("--rss-mb", type=float, default=200.0, help="peak RSS bound of a case [MB] (default: 200)")
    ap.add_argument("--only", help="run the cases whose option or kind contains this text")
    ap.add_argument("--no-nodes", action="store_true", help="leave out the nodes' --params-file cases")
    ap.add_argument("--json", metavar="FILE", help="write every case's result")
    args = ap.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="srms-hostile-") as d:
        rc, FIT, _, _ = (lambda r: (r.returncode, r.stdout, 0, 0))(subprocess.run(
            cli(["calibrate", "--measured", MEASURED, "--fit", "end_effector.length", "--json"]),
            capture_output=True, text=True, timeout=300))
        assert rc == 0, "calibration for the corpus failed"
        with open(os.path.join(d, "fit.json"), "w") as f:
            f.write(FIT)
        cases = input_cases(d) + written_cases(d)
        if not args.no_nodes:
            cases += node_cases(d)
        if args.only:
            cases = [c for c in cases if args.only in c["option"] or args.only in c["kind"]]
        if not args.only or any(args.only in x for x in list(RESUMED) + list(RESUMED_KINDS)):
            res_cases = resumed_cases(d, args.timeout)
            cases += [c for c in res_cases if not args.only or args.only in c["option"] or args.only in c["kind"]]
        print(f"{len(cases)} cases, {args.jobs} at a time, timeout {args.timeout:g} s, RSS bound {args.rss_mb:g} MB",
              flush=True)
        t0 = time.monotonic()
        valid = [c for c in cases if c["kind"] == "valid"]
        with concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
            results = list(pool.map(lambda c: run_case(c, 10 * args.timeout, args.rss_mb), valid))
            fresh = {r["option"]: r["rss_mb"] for r in results}
            rest = [dict(c, fresh_mb=c.get("fresh_mb") or fresh.get(c["option"], 0.0)) for c in cases
                    if c["kind"] != "valid"]
            results += list(pool.map(lambda c: run_case(c, args.timeout, args.rss_mb), rest))
        bad = [r for r in results if r["category"] not in ("ok", "bad-rows-exit-3")]
        print(table(results))
        print(f"{len(results)} cases in {time.monotonic() - t0:.0f} s; not ok: {len(bad)}")
        if args.json:
            with open(args.json, "w") as f:
                json.dump(results, f, indent=1)
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
