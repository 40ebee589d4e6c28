"""Fixtures: a reproducible generator, the iiwa model, a running server."""

from __future__ import annotations

import os
import subprocess
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from helpers import chromium_path, selfmotion_binary, server_config
from playwright.sync_api import Browser, sync_playwright

import selfmotion


@pytest.fixture
def rng() -> np.random.Generator:
    return np.random.default_rng(20261213)


@pytest.fixture(scope="session")
def kin() -> selfmotion.Kinematics:
    return selfmotion.Kinematics.iiwa7()


@pytest.fixture
def server(tmp_path: Path) -> Iterator[Path]:
    """A running `selfmotion serve` on unique services; yields its config file path."""
    prefix = f"pytest-{os.getpid()}-{tmp_path.name}"
    config = tmp_path / "server.toml"
    config.write_text(server_config(prefix))
    proc = subprocess.Popen(
        [str(selfmotion_binary()), "serve", "--config", str(config), "--duration", "60"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        yield config
    finally:
        proc.terminate()
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope="module")
def browser() -> Iterator[Browser]:
    """Headless Debian Chromium through Playwright, one per test module."""
    with sync_playwright() as p:
        b = p.chromium.launch(
            executable_path=chromium_path(),
            args=["--no-sandbox", "--disable-background-networking", "--disable-component-update",
                  "--disable-sync", "--no-first-run"],
        )
        yield b
        b.close()
