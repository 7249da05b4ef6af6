"""The embedded default setup, shipped with the package so `lila-run` works with no arguments."""
from __future__ import annotations

from importlib import resources

import yaml


def default_setup() -> dict:
    return yaml.safe_load((resources.files(__name__) / "default.yaml").read_text())
