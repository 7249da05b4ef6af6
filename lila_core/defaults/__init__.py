"""The embedded default setup, shipped with the package so `lila-run` works with no arguments."""
from __future__ import annotations

from importlib import resources

import yaml


def default_setup() -> dict:
    here = resources.files(__name__)
    data = yaml.safe_load((here / "default.yaml").read_text())
    data["input"]["path"] = str(here / "cross-right.jsonl")
    return data
