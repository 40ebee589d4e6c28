#!/usr/bin/env python3
"""Does the console disturb the control loop, and how long is the operator's loop? Runs `selfmotion
serve` (release build, kinematic backend) for 20 s alone, then 20 s with `--console` and a headless
Chromium page driving the arm — in desktop mode (clutch held, the hand stepping up and down), then
in VR mode under the IWER emulator (right trigger held, the controller moving up and down), then
in desktop mode again over HTTPS/WSS (`--tls`, bound to every address, the page opened at the
machine's network address as a headset would, Chromium trusting the certificate by its pin) — and
prints the loop's period error (from the server's 1 Hz status lines, first 3 s skipped), overruns,
and the page's smoothed round trips: input → state acknowledging it, and input → that state drawn.

    cargo build --release -p selfmotion-server --bin selfmotion
    .venv/bin/python benches/console_loop.py
"""
import subprocess, sys, time, re, statistics, tempfile
sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parents[1] / "python" / "tests"))
from helpers import chromium_path, free_port
from playwright.sync_api import sync_playwright

def run(mode: str, seconds: int = 20):
    port = free_port()
    args = ["./target/release/selfmotion", "serve", "--backend", "kinematic", "--duration", str(seconds)]
    if mode in ("desktop", "vr"):
        args += ["--console", "--bind", f"127.0.0.1:{port}", "--web", "web/dist"]
    if mode == "tls":
        args += ["--console", "--bind", f"0.0.0.0:{port}", "--web", "web/dist", "--tls"]
    env = dict(__import__("os").environ, XDG_CONFIG_HOME=tempfile.mkdtemp())
    p = subprocess.Popen(args, stdout=subprocess.PIPE, text=True, env=env)
    url, pin, head = f"http://127.0.0.1:{port}/", None, []
    if mode == "tls":
        while not head or not head[-1].startswith("console: open "):
            head.append(p.stdout.readline())
            if head[-1].startswith("console: certificate public key pin"):
                pin = head[-1].split()[-1]
        url = head[-1].split()[-1]
    lat = drawn = None
    if mode != "alone":
        with sync_playwright() as pw:
            extra = [f"--ignore-certificate-errors-spki-list={pin}"] if pin else []
            b = pw.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox", *extra])
            page = b.new_page()
            time.sleep(1)
            page.goto(url + ("?emulate=1" if mode == "vr" else ""))
            page.wait_for_function("() => window.selfmotionConsole && window.selfmotionConsole.connection.state", timeout=20000)
            t0 = time.time()
            if mode in ("desktop", "tls"):
                page.keyboard.down("Space")
                while time.time() - t0 < seconds - 4:
                    page.keyboard.press("KeyR"); time.sleep(0.2); page.keyboard.press("KeyF"); time.sleep(0.2)
            else:
                page.evaluate("() => window.selfmotionConsole.enterVR()")
                page.wait_for_function("() => window.selfmotionConsole.frames > 5", timeout=15000)
                move = "(y) => window.xrDevice.controllers.right.position.set(0.2, y, -0.3)"
                page.evaluate(move, 1.2)
                time.sleep(0.3)
                page.evaluate("() => window.xrDevice.controllers.right.updateButtonValue('trigger', 1.0)")
                while time.time() - t0 < seconds - 4:
                    page.evaluate(move, 1.25); time.sleep(0.2); page.evaluate(move, 1.2); time.sleep(0.2)
            lat = page.evaluate("() => window.selfmotionConsole.connection.latency")
            drawn = page.evaluate("() => window.selfmotionConsole.drawnLatency")
            b.close()
    out = "".join(head) + p.communicate()[0]
    lines = [l for l in out.splitlines() if l.startswith("t=")][3:]
    p50 = [int(re.search(r"period_error_p50=(\d+)us", l).group(1)) for l in lines]
    p99 = [int(re.search(r"p99=(\d+)us", l).group(1)) for l in lines]
    ov = [int(re.search(r"overruns=(\d+)", l).group(1)) for l in lines]
    return statistics.median(p50), max(p99), statistics.median(p99), ov[-1] if ov else None, lat, drawn


def ms(v):
    return f"{v:.1f} ms" if v is not None else "—"


print(f"{'run':<28} {'period error p50':>17} {'p99 (median s)':>15} {'p99 (worst s)':>14} {'overruns':>9} {'input→state':>12} {'input→drawn':>12}")
for mode, name in (("alone", "serve alone"), ("desktop", "serve --console + page"), ("vr", "serve --console + page, VR"),
                   ("tls", "serve --console --tls + page")):
    p50, worst, p99, overruns, lat, drawn = run(mode)
    print(f"{name:<28} {p50:>14} µs {p99:>12} µs {worst:>11} µs {overruns:>9} {ms(lat):>12} {ms(drawn):>12}")
