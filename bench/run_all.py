"""Run every benchmark in bench/ in turn (each prints its own figures)."""
import pathlib
import runpy
import sys

if __name__ == "__main__":  # guarded: Dask's worker processes (bench_sweep.py) re-import the main module
    status = 0
    for path in sorted(pathlib.Path(__file__).parent.glob("bench_*.py")):
        print(f"== {path.name}", flush=True)
        sys.argv = [str(path)]
        try:
            runpy.run_path(str(path), run_name="__main__")
        except SystemExit as e:  # a benchmark's own verdict (bench_certify.py); the others still run
            status = status or (e.code if isinstance(e.code, int) else 1)
    sys.exit(status)
