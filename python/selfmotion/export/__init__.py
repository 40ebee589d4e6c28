"""Exports of recordings to the formats other tools read: :func:`export_lerobot` (LeRobot v3)."""

from __future__ import annotations

from .lerobot import LeRobotExport, export_lerobot

__all__ = ["LeRobotExport", "export_lerobot"]
