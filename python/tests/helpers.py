"""Helpers shared by the tests: repository paths, random configurations, the server binary."""

from __future__ import annotations

import os
import ssl
import subprocess
from pathlib import Path

import numpy as np

import selfmotion

ROOT = Path(__file__).resolve().parents[2]


def random_configs(kin: selfmotion.Kinematics, rng: np.random.Generator, n: int) -> list[np.ndarray]:
    """Configurations strictly inside the limits (90 % of each range)."""
    lo, hi = kin.lower, kin.upper
    mid, half = (lo + hi) / 2, (hi - lo) / 2 * 0.9
    return [mid + half * rng.uniform(-1, 1, kin.dof) for _ in range(n)]


def selfmotion_binary() -> Path:
    """The `selfmotion` binary: $SELFMOTION_BIN, or the newer of the workspace's debug/release
    builds (built here if neither exists)."""
    env = os.environ.get("SELFMOTION_BIN")
    if env:
        return Path(env)
    built = [ROOT / "target" / p / "selfmotion" for p in ("debug", "release")]
    built = [b for b in built if b.exists()]
    if built:
        return max(built, key=lambda b: b.stat().st_mtime)
    subprocess.run(["cargo", "build", "--locked", "--bin", "selfmotion"], cwd=ROOT, check=True)
    return ROOT / "target" / "debug" / "selfmotion"


def server_config(prefix: str, backend: str = "kinematic") -> str:
    """A server configuration on services unique to one test."""
    p = prefix
    return (
        f'backend = "{backend}"\n[loop]\nrealtime_priority = 0\nlock_memory = false\n'
        # Tests share a noisy 2-core machine: a stall is 100 missed periods here (production: 5).
        "overrun_budget_us = 20000.0\nmax_missed_periods = 100\n"
        f'[services]\ninput = "{p}/input"\nstate = "{p}/state"\nfeedback = "{p}/feedback"\n'
        f'joint_command = "{p}/cmd"\njoint_state = "{p}/js"\nevent = "{p}/event"\n'
    )


def free_port() -> int:
    """A TCP port nobody listens on right now."""
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


# The input timeout of the servers the browser tests drive (`ConsoleServer(input_timeout=…)`).
# Headless Chromium renders in software; on a machine whose cores are busy with other work its
# timers and frames come late, and a gap longer than the product's 0.1 s (plus the gateway's
# 0.25 s bridge) holds the arm and re-anchors the clutch — the hand's motion in the gap is lost
# and a test that drives the arm to a target waits for it in vain. The page's behaviour is what
# those tests check; the timeout itself is checked by the serve and gateway tests at 0.1 s.
BROWSER_INPUT_TIMEOUT = 1.0


class ConsoleServer:
    """`selfmotion serve --console` on unique services and a free port (a context manager)."""

    def __init__(
        self,
        tmp: Path,
        q_start_deg: list[float] | None = None,
        bind: str = "127.0.0.1",
        port: int | None = None,
        tls: bool = False,
        config_home: Path | None = None,
        input_timeout: float | None = None,
    ) -> None:
        """`tls`: `--tls`, the certificate generated in (or reused from) `config_home`
        (default: a directory of this test) instead of the user's configuration directory.
        `input_timeout`: `[teleop.input] timeout` in s (default: the product's 0.1 s)."""
        import time as _time

        self.tls = tls
        self.cert_path: Path | None = None
        self.fingerprint = ""
        self.spki_pin = ""
        self.cert_generated = False
        self.port = port if port is not None else free_port()
        prefix = f"console-{os.getpid()}-{tmp.name}-{self.port}"
        text = server_config(prefix)
        if q_start_deg is not None:
            text += "[robot]\nq_start_deg = [" + ", ".join(str(v) for v in q_start_deg) + "]\n"
        if input_timeout is not None:
            text += f"[teleop.input]\ntimeout = {input_timeout}\n"
        self.config = tmp / f"console-{self.port}.toml"
        self.config.write_text(text)
        env = dict(os.environ)
        env["XDG_CONFIG_HOME"] = str(config_home or tmp / "config")
        self.proc = subprocess.Popen(
            [str(selfmotion_binary()), "serve", "--config", str(self.config), "--duration", "120",
             "--console", "--bind", f"{bind}:{self.port}", "--web", str(ROOT / "web" / "dist")]
            + (["--tls"] if tls else []),
            stdout=subprocess.PIPE,
            stderr=subprocess.STDOUT,
            text=True,
            env=env,
        )
        self.url = ""
        seen = []
        deadline = _time.monotonic() + 30
        assert self.proc.stdout is not None
        while _time.monotonic() < deadline:
            line = self.proc.stdout.readline()
            if not line:
                break
            seen.append(line)
            if line.startswith("console: certificate /"):
                # console: certificate PATH (generated|kept), SHA-256 AA:BB:…
                where, fingerprint = line.split(", SHA-256 ", 1)
                path, origin = where[len("console: certificate "):].rsplit(" (", 1)
                self.cert_path = Path(path)
                self.cert_generated = origin.startswith("generated")
                self.fingerprint = fingerprint.strip()
            if line.startswith("console: certificate public key pin (sha256/base64) "):
                self.spki_pin = line.rsplit(" ", 1)[1].strip()
            if line.startswith("console: open "):
                self.url = line.split("console: open ", 1)[1].strip()
                break
        if not self.url:
            self.close()
            raise RuntimeError("the server did not print the console URL:\n" + "".join(seen))
        self.token = self.url.split("token=", 1)[1] if "token=" in self.url else None
        # Keep draining stdout so the server never blocks on a full pipe.
        import threading

        threading.Thread(target=lambda: [None for _ in self.proc.stdout or []], daemon=True).start()
        self.wait_ready()

    def wait_ready(self, timeout: float = 20.0) -> None:
        """Waits until the gateway relays states (its iceoryx2 client found the server)."""
        import json
        import time as _time

        from websockets.sync.client import connect

        query = f"?token={self.token}" if self.token else ""
        deadline = _time.monotonic() + timeout
        with connect(self.ws + query, open_timeout=5, ssl=self.ssl_context()) as ws:
            while _time.monotonic() < deadline:
                msg = json.loads(ws.recv(timeout=max(0.01, deadline - _time.monotonic())))
                if msg["type"] == "state":
                    return
        raise RuntimeError("the console gateway relays no state")

    @property
    def http(self) -> str:
        return f"{'https' if self.tls else 'http'}://127.0.0.1:{self.port}"

    @property
    def ws(self) -> str:
        return f"{'wss' if self.tls else 'ws'}://127.0.0.1:{self.port}/ws"

    def ssl_context(self) -> ssl.SSLContext | None:
        """A client context that trusts exactly the gateway's certificate (hostnames checked)."""
        if not self.tls:
            return None
        assert self.cert_path is not None, "the server printed no certificate"
        return ssl.create_default_context(cafile=str(self.cert_path))

    def close(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()
            self.proc.wait()

    def __enter__(self) -> "ConsoleServer":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def artifacts_dir() -> Path:
    """Where tests leave screenshots: $SELFMOTION_ARTIFACTS or test-artifacts/ in the checkout."""
    d = Path(os.environ.get("SELFMOTION_ARTIFACTS", ROOT / "test-artifacts"))
    d.mkdir(parents=True, exist_ok=True)
    return d


def chromium_path() -> str:
    """The system Chromium (Debian package); $CHROMIUM overrides."""
    return os.environ.get("CHROMIUM", "/usr/bin/chromium")
