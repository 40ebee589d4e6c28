#!/usr/bin/env python3
"""Does `selfmotion serve` run in-process by the Python package (the `selfmotion` console script:
the extension module's `main`, GIL released) keep the binary's loop? Runs the cargo-built release
binary and the installed script alternately, `serve --backend kinematic` for 20 s each, twice,
and prints the loop's period error (from the 1 Hz status lines, first 3 s skipped) and overruns.

    cargo build --release -p selfmotion-server --bin selfmotion
    ./scripts/python-env
    .venv/bin/python benches/serve_in_process.py
"""
import re
import statistics
import subprocess

RUNS = [("binary (target/release/selfmotion)", ["./target/release/selfmotion"]),
        ("wheel script (.venv/bin/selfmotion)", [".venv/bin/selfmotion"])]


def run(command: list[str], seconds: int = 20) -> tuple[float, float, float, int]:
    out = subprocess.run(command + ["serve", "--backend", "kinematic", "--duration", str(seconds)],
                         capture_output=True, text=True, check=True).stdout
    lines = [line for line in out.splitlines() if line.startswith("t=")][3:]
    p50 = [int(re.search(r"period_error_p50=(\d+)us", line).group(1)) for line in lines]
    p99 = [int(re.search(r"p99=(\d+)us", line).group(1)) for line in lines]
    overruns = int(re.search(r"(\d+) overruns", out).group(1))
    return statistics.median(p50), statistics.median(p99), max(p99), overruns


print(f"{'run':<38} {'period error p50':>17} {'p99 (median s)':>15} {'p99 (worst s)':>14} {'overruns':>9}")
for _ in range(2):
    for name, command in RUNS:
        p50, p99, worst, overruns = run(command)
        print(f"{name:<38} {p50:>14} µs {p99:>12} µs {worst:>11} µs {overruns:>9}")
