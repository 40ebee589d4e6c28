#!/usr/bin/env python3
"""Does the console disturb the control loop? Runs `selfmotion serve` (release build, kinematic
backend) for 20 s alone, then 20 s with `--console` and a headless Chromium page driving the arm
(desktop mode, clutch held, the hand stepping up and down), and prints the loop's period error
(from the server's 1 Hz status lines, first 3 s skipped), overruns, and the page's smoothed
input → state round trip.

    cargo build --release -p selfmotion-server --bin selfmotion
    .venv/bin/python benches/console_loop.py
"""
import subprocess, sys, time, re, statistics
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "python" / "tests"))
from helpers import chromium_path, free_port
from playwright.sync_api import sync_playwright

def run(console: bool, seconds: int = 20):
    port = free_port()
    args = ["./target/release/selfmotion", "serve", "--backend", "kinematic", "--duration", str(seconds)]
    if console:
        args += ["--console", "--bind", f"127.0.0.1:{port}"]
    p = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    if console:
        with sync_playwright() as pw:
            b = pw.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
            page = b.new_page()
            time.sleep(1)
            page.goto(f"http://127.0.0.1:{port}/")
            page.wait_for_function("() => window.selfmotionConsole && window.selfmotionConsole.connection.state", timeout=20000)
            page.keyboard.down("Space")
            t0 = time.time()
            while time.time() - t0 < seconds - 4:
                page.keyboard.press("KeyR"); time.sleep(0.2); page.keyboard.press("KeyF"); time.sleep(0.2)
            lat = page.evaluate("() => window.selfmotionConsole.connection.latency")
            b.close()
    else:
        lat = None
    out = p.communicate()[0]
    lines = [l for l in out.splitlines() if l.startswith("t=")][3:]
    p50 = [int(re.search(r"period_error_p50=(\d+)us", l).group(1)) for l in lines]
    p99 = [int(re.search(r"p99=(\d+)us", l).group(1)) for l in lines]
    ov = [int(re.search(r"overruns=(\d+)", l).group(1)) for l in lines]
    return statistics.median(p50), max(p99), statistics.median(p99), ov[-1] if ov else None, lat, len(lines)

print(f"{'run':<22} {'period error p50':>17} {'p99 (median s)':>15} {'p99 (worst s)':>14} {'overruns':>9} {'page RTT':>9}")
for console in (False, True):
    p50, worst, p99, overruns, lat, n = run(console)
    name = "serve --console + page" if console else "serve alone"
    rtt = f"{lat:.1f} ms" if lat is not None else "—"
    print(f"{name:<22} {p50:>14} µs {p99:>12} µs {worst:>11} µs {overruns:>9} {rtt:>9}")
