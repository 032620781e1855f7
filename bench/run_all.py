"""Run every benchmark in bench/ in turn (each prints its own figures).

bench_exudyn.py (srms against Exudyn at matched accuracy) runs only when exudyn is importable
(setup.py's ``bench`` extra); otherwise one line says it is skipped.  The campaigns that take
hours on one core (:data:`CAMPAIGNS`: bench_brake_energy.py's 1000 switch sequences) run a
short version here, their full size only with ``--all``."""
import importlib.util
import pathlib
import runpy
import sys

#: benchmark -> the module it needs besides the project's (skipped without it)
NEEDS = {"bench_exudyn.py": "exudyn"}
#: benchmark -> the arguments of its short run (``--all``: none, the full campaign)
CAMPAIGNS = {"bench_brake_energy.py": ["--n", "20", "--max-duration", "5"]}

if __name__ == "__main__":  # guarded: Dask's worker processes (bench_sweep.py) re-import the main module
    full = "--all" in sys.argv[1:]
    status = 0
    for path in sorted(pathlib.Path(__file__).parent.glob("bench_*.py")):
        print(f"== {path.name}", flush=True)
        if path.name in NEEDS and importlib.util.find_spec(NEEDS[path.name]) is None:
            print(f"skipped: {NEEDS[path.name]} is not installed (pip install -e '.[bench]')", flush=True)
            continue
        sys.argv = [str(path)] + ([] if full else CAMPAIGNS.get(path.name, []))
        try:
            runpy.run_path(str(path), run_name="__main__")
        except SystemExit as e:  # a benchmark's own verdict (bench_certify.py); the others still run
            status = status or (e.code if isinstance(e.code, int) else 1)
    sys.exit(status)
