"""Shared fixtures: small experiment sizes, a reservoir cache, the `purkinje` CLI binary."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

import purkinje

REPO = Path(__file__).resolve().parents[2]


def small_config(name: str = "small", steps: int = 3) -> dict:
    """The `run` preset's recommended condition at test sizes (a few seconds)."""
    cfg = purkinje.config("run")
    cfg["name"] = name
    cfg["conditions"] = [c for c in cfg["conditions"] if c["name"] == "recommended"]
    cfg.pop("compare_to", None)
    cfg["runs"] = 1
    cfg["babble"]["points"] = 150
    cfg["ik"]["max_epochs"] = 40
    cfg["noise_floor_repeats"] = 1
    cfg["mlp_only_repeats"] = 0
    cfg["reservoirs"]["rebasics"]["modules"] = 8
    cfg["conditions"][0]["loop"]["max_steps"] = steps
    return purkinje.config(cfg)


@pytest.fixture(scope="session")
def cache_dir(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("reservoir-cache")


@pytest.fixture(scope="session")
def cli() -> Path:
    """The `purkinje` binary: $PURKINJE_CLI, else the workspace's target/{release,debug}."""
    env = os.environ.get("PURKINJE_CLI")
    candidates = [Path(env)] if env else []
    candidates += [REPO / "target" / "release" / "purkinje", REPO / "target" / "debug" / "purkinje"]
    which = shutil.which("purkinje")
    if which:
        candidates.append(Path(which))
    for c in candidates:
        if c.is_file() and os.access(c, os.X_OK):
            return c
    pytest.skip(
        "the purkinje CLI binary is not built (cargo build -p purkinje, or set PURKINJE_CLI): "
        "the comparisons with the CLI are skipped"
    )
