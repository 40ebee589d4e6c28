"""The ctypes mirror in selfmotion.protocol matches the Rust message layouts byte for byte."""

from __future__ import annotations

import ctypes
import re

import pytest

from selfmotion import _native, protocol

from helpers import ROOT

LAYOUTS = {name: (type_name, size, align, fields) for name, type_name, size, align, fields in _native.message_layouts()}


def test_every_rust_message_has_a_mirror() -> None:
    assert set(LAYOUTS) == set(protocol.MESSAGES)


@pytest.mark.parametrize("name", sorted(LAYOUTS))
def test_mirror_layout_matches_rust(name: str) -> None:
    type_name, size, align, fields = LAYOUTS[name]
    mirror = protocol.MESSAGES[name]
    assert mirror.type_name() == type_name
    assert ctypes.sizeof(mirror) == size
    assert ctypes.alignment(mirror) == align
    assert [f[0] for f in mirror._fields_] == [f[0] for f in fields]
    for field, offset, fsize in fields:
        descriptor = getattr(mirror, field)
        assert (descriptor.offset, descriptor.size) == (offset, fsize), field


def test_sizes_match_docs_protocol_md() -> None:
    doc = (ROOT / "docs" / "protocol.md").read_text()
    for name, (type_name, size, _, _) in LAYOUTS.items():
        short = type_name.split("::")[1]
        assert re.search(rf"{short}\b.*\b{size}\s*(B|bytes)", doc), f"{type_name} ({size} B) not in docs/protocol.md"


def test_status_codes_are_stable() -> None:
    codes = _native.status_codes()
    assert codes["ok"] == 0 and codes["halt_joint_limit"] == 20 and codes["backend_fault"] == 33
