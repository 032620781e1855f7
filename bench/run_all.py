"""Run every benchmark in bench/ in turn (each prints its own figures)."""
import pathlib
import runpy
import sys

for path in sorted(pathlib.Path(__file__).parent.glob("bench_*.py")):
    print(f"== {path.name}", flush=True)
    sys.argv = [str(path)]
    runpy.run_path(str(path), run_name="__main__")
