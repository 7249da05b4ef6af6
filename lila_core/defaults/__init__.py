"""The embedded default setup, shipped with the package so `lila-run` works with no arguments."""
from __future__ import annotations

from importlib import resources
from typing import Any

import yaml


def default_setup() -> dict[str, Any]:
    return yaml.safe_load((resources.files(__name__) / "default.yaml").read_text())
