"""Run every benchmark in bench/ in turn (each prints its own figures)."""
import pathlib
import runpy
import sys

if __name__ == "__main__":  # guarded: Dask's worker processes (bench_sweep.py) re-import the main module
    for path in sorted(pathlib.Path(__file__).parent.glob("bench_*.py")):
        print(f"== {path.name}", flush=True)
        sys.argv = [str(path)]
        runpy.run_path(str(path), run_name="__main__")
