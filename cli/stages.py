"""The export stages between a toolpath and its files: options every path command shares.

A stage is a module of :mod:`meshmap.cli` listed in :data:`STAGES`, with

* ``add_args(parser)``: its options (an argument group of its own);
* ``prepare(args, toolpath) -> toolpath``: the path as the files get it (resampled, checked,
  with the stage's report added), or the same path when none of its options is given;
* ``options(args) -> dict``: settings for writers by writer name (``{"gcode": settings}``),
  checked before any work is done, so a bad value fails before the solve;
* optionally ``inputs(args) -> list``: the files its options read (a printer profile, start
  code), which no output may overwrite.

``meshmap map``, ``place`` and ``spline`` run every stage, in order, on the path they make;
the formats' writers then take the prepared path and their settings.
"""

from __future__ import annotations

import argparse
import importlib
from types import ModuleType
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from meshmap.toolpath import Toolpath

#: The stages, in the order they run (resampling first: every later stage and every file
#: takes its samples; clearance last: it checks the samples the files get).
STAGES: tuple[str, ...] = ("resample_stage", "gcode_stage", "poses_stage", "picture_stage",
           "clearance_stage")


def _modules() -> list[ModuleType]:
    return [importlib.import_module(f"meshmap.cli.{name}") for name in STAGES]


def add_stage_args(p: argparse.ArgumentParser) -> None:
    """Every stage's options."""
    for stage in _modules():
        stage.add_args(p)


def writer_options(args: argparse.Namespace) -> dict[str, object]:
    """Every stage's settings for writers, by writer name (checked here, before the work)."""
    out: dict[str, object] = {}
    for stage in _modules():
        out.update(stage.options(args))
    return out


def stage_inputs(args: argparse.Namespace) -> list[str]:
    """The files every stage's options read (none of them may be overwritten)."""
    out: list[str] = []
    for stage in _modules():
        if hasattr(stage, "inputs"):
            out += stage.inputs(args)
    return out


def prepare(args: argparse.Namespace, toolpath: Toolpath) -> Toolpath:
    """The toolpath after every stage."""
    for stage in _modules():
        toolpath = stage.prepare(args, toolpath)
    return toolpath
