"""Reading the project's JSON files (dataset index, model metadata) with errors that name the file."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from .errors import LilaError


def read_object(path: Path) -> dict[str, Any]:
    """The JSON object in ``path``; a LilaError for unreadable text, invalid JSON or a non-object."""
    try:
        data = json.loads(Path(path).read_text())
    except json.JSONDecodeError as exc:
        raise LilaError(f"{path}: not valid JSON ({exc})") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise LilaError(f"{path}: cannot read ({exc})") from None
    if not isinstance(data, dict):
        raise LilaError(f"{path}: expected a JSON object")
    return data
