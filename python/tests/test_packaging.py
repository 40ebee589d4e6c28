"""What a pip user gets: the sdist and the abi3 wheel build, install into clean virtualenvs (no
source tree, no Rust needed for the wheel), and the installed ``selfmotion serve`` runs a
server that a ``Session`` and a live ``Client`` of the installed package use; ``python -m
selfmotion`` is the same command line; the console page comes with the package.

Slow (the sdist compiles the crates from the archive, sharing the workspace's ``target/`` so
dependencies are not rebuilt); it is part of the test command all the same. Both are built in the
Cargo profile of the test command's extension (``SELFMOTION_PROFILE``, ``dev`` there), so they
share what ``cargo test`` compiled; a release differs only by ``[profile.release]``'s
optimisation (docs/development.md)."""

from __future__ import annotations

import os
import subprocess
import tarfile
import time
import urllib.request
import venv
import zipfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from helpers import ROOT, free_port, server_config

# The client side, run by the installed package's interpreter outside the source tree.
CLIENT = r'''
import sys, time
import numpy as np
import selfmotion

config = sys.argv[1]
# Offline: the control core and the simulated arm in-process.
with selfmotion.Session() as s:
    st = s.step(selfmotion.Hand(position=[0.3, -0.2, 1.0], trigger=1.0), periods=10)
    assert st.q.shape == (7,), st
# Live: clutch and move 5 cm up against the installed `selfmotion serve`.
client = selfmotion.Client(timeout=20.0, config=config)
# The clutch engages on a press edge: the hand comes in released, then presses.
client.send(right=selfmotion.Hand(position=(0.3, -0.2, 1.0), trigger=0.0))
time.sleep(0.05)
p0 = None
for k in range(600):
    z = 1.0 + 0.05 * min(1.0, k / 300)
    client.send(right=selfmotion.Hand(position=(0.3, -0.2, z), trigger=1.0))
    st = client.state()
    if p0 is None and st.mode == "end_effector":
        p0 = st.flange[:3, 3].copy()
    time.sleep(0.002)
assert p0 is not None, "the server never took the input"
moved = st.flange[:3, 3] - p0
client.close()
print("moved", float(moved[2]))
assert abs(moved[2] - 0.05) < 0.01 and abs(moved[0]) < 0.01, moved
'''


def run(cmd: list[str], **kw: object) -> subprocess.CompletedProcess[str]:
    out = subprocess.run(cmd, capture_output=True, text=True, **kw)  # type: ignore[call-overload]
    assert out.returncode == 0, f"{cmd} failed:\n{out.stdout}\n{out.stderr}"
    return out


# The Cargo profile the wheels are built with (see the module's docstring).
PROFILE = os.environ.get("SELFMOTION_PROFILE", "release")


def fresh_venv(where: Path) -> Path:
    venv.EnvBuilder(with_pip=True, clear=True).create(where)
    return where / "bin"


@pytest.fixture(scope="module")
def artifacts(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    """The sdist and the release wheel, built by maturin (as pyproject.toml pins it) as a release
    would build them."""
    out = tmp_path_factory.mktemp("dist")
    tools = fresh_venv(tmp_path_factory.mktemp("tools"))
    run([str(tools / "pip"), "install", "--quiet", "--disable-pip-version-check", "maturin>=1.16,<2"])
    run([str(tools / "maturin"), "sdist", "--out", str(out)], cwd=ROOT)
    run([str(tools / "maturin"), "build", "--profile", PROFILE, "--out", str(out)], cwd=ROOT)
    (sdist,) = out.glob("selfmotion-*.tar.gz")
    (wheel,) = out.glob("selfmotion-*.whl")
    yield {"sdist": sdist, "wheel": wheel}


def test_the_wheel_is_abi3_manylinux_for_python_3_10_on_and_carries_the_page(artifacts: dict[str, Path]) -> None:
    wheel = artifacts["wheel"]
    assert "-cp310-abi3-manylinux_2_34_x86_64" in wheel.name, wheel.name
    names = zipfile.ZipFile(wheel).namelist()
    assert "selfmotion/web/index.html" in names and "selfmotion/_native.pyi" in names
    entry_points = next(n for n in names if n.endswith("entry_points.txt"))
    scripts = zipfile.ZipFile(wheel).read(entry_points).decode().replace(" ", "")
    assert "selfmotion=selfmotion.__main__:entry" in scripts, scripts


def test_the_sdist_carries_every_file_the_crates_compile_in(artifacts: dict[str, Path]) -> None:
    names = {n.split("/", 1)[1] for n in tarfile.open(artifacts["sdist"]).getnames() if "/" in n}
    for needed in ("urdf/iiwa7.urdf", "scenarios/thesis_front_to_back.toml",
                   "scenarios/thesis_with_table.toml", "crates/server/proto/fri.proto",
                   "crates/server/schemas/foxglove/SceneUpdate.json", "Cargo.lock"):
        assert needed in names, needed


@pytest.mark.parametrize("kind", ["wheel", "sdist"])
def test_installed_package_serves_and_a_session_and_a_live_client_drive_it(
    kind: str, artifacts: dict[str, Path], tmp_path: Path
) -> None:
    bin_dir = fresh_venv(tmp_path / "venv")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "SELFMOTION_WEB", "VIRTUAL_ENV")}
    # The sdist compiles here; the workspace's target/ keeps the dependencies built once.
    env["CARGO_TARGET_DIR"] = str(ROOT / "target")
    env["MATURIN_PEP517_ARGS"] = f"--profile {PROFILE}"
    run([str(bin_dir / "pip"), "install", "--quiet", "--disable-pip-version-check", str(artifacts[kind])],
        env=env, cwd=tmp_path)
    work = tmp_path / "elsewhere"
    work.mkdir()
    assert run([str(bin_dir / "python"), "-m", "selfmotion", "--version"], cwd=work, env=env).stdout.startswith(
        "selfmotion ")
    bad = subprocess.run([str(bin_dir / "selfmotion"), "no-such-command"], cwd=work, env=env,
                         capture_output=True, text=True)
    assert bad.returncode == 2 and "no-such-command" in bad.stderr

    config = work / "server.toml"
    config.write_text(server_config(f"pkg-{os.getpid()}-{kind}"))
    port = free_port()
    server = subprocess.Popen(
        [str(bin_dir / "selfmotion"), "serve", "--config", str(config), "--duration", "120",
         "--console", "--bind", f"127.0.0.1:{port}"],
        cwd=work, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        page = ""
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not page:
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/", timeout=2) as r:
                    page = r.read().decode()
            except OSError:
                time.sleep(0.2)
        assert "<html" in page.lower(), "the installed console serves no page"
        out = run([str(bin_dir / "python"), "-c", CLIENT, str(config)], cwd=work, env=env, timeout=120)
        assert out.stdout.startswith("moved ")
    finally:
        server.terminate()
        try:
            output, _ = server.communicate(timeout=15)
        except subprocess.TimeoutExpired:
            server.kill()
            output, _ = server.communicate()
    assert server.returncode == 0, output
    assert "stopped after" in output, output
