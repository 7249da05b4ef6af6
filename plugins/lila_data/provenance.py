"""Where the bundled models come from, checkably: the fingerprint of one demonstration per dataset.

``make models`` writes ``provenance.json`` beside the bundled models: for each dataset it trained on, the task,
style, seed and recording settings (``--until``, ``--set``) of its first demonstration and a fingerprint of its
joint path. A test records that one
demonstration again with today's scene, expert, loop and safety filter, and compares fingerprints: when they
differ, the bundled models were made by a pipeline that no longer exists, and ``make models`` is due.

    python -m lila_data.provenance OUT.json DATASET...
    python -m lila_data.provenance --bundle MODELS GEOMETRY-lila.json GEOMETRY-nolang.json DATASET...

``--bundle`` is ``make models``' last step: for each method, the candidate the ``lila inspect`` ranking in its
geometry file puts first (docs/lila.md, "Choosing a model") is copied to MODELS/<method>, and MODELS/provenance.json
gets its demonstrations' fingerprint (the ``demos-lila`` folder beside the candidate, as ``demos-<method>``), the
other datasets', and every candidate's ranking.
"""
from __future__ import annotations

import hashlib
import json
import shutil
import sys
from pathlib import Path

import numpy as np

from lila_core.datasets import Dataset
from lila_core.jsonfile import read_object


def fingerprint(q: np.ndarray) -> str:
    """SHA-256 of a joint path rounded to 10 µrad (bit-exact replays agree; any change of recipe does not)."""
    return hashlib.sha256(np.round(np.asarray(q, dtype=np.float64), 5).tobytes()).hexdigest()


def first_demo(folder: Path) -> dict:
    index = read_object(folder / "index.json")
    entry = index["demos"][0]
    demo = next(d for d in Dataset.load(folder).demos if d.task == entry["task"])
    return {"task": entry["task"], "style": entry["style"], "seed": int(entry["seed"]),
            "recording": entry.get("recording", {}), "steps": len(demo.q), "q_sha256": fingerprint(demo.q)}


def bundle(models: Path, geometries: list[Path], datasets: list[Path]) -> dict:
    """Copy each method's first-ranked candidate into ``models`` and describe where every bundled model came from."""
    out: dict = {}
    choice = {}
    for path in geometries:
        ranking = read_object(path).get("ranking")
        if not ranking:
            raise SystemExit(f"{path}: no ranking (it needs several models: `lila inspect A B ... --json`)")
        chosen = Path(ranking[0]["model"])
        method = chosen.name
        target = models / method
        if target.exists():
            shutil.rmtree(target)
        shutil.copytree(chosen, target)
        out[f"demos-{method}"] = first_demo(chosen.parent / "demos-lila")
        choice[method] = {"chosen": str(chosen), "by": str(path), "ranking": ranking}
    out.update({Path(d).name: first_demo(Path(d)) for d in datasets})
    out["choice"] = choice
    return out


def main(argv: list[str]) -> int:
    if argv[:1] == ["--bundle"] and len(argv) >= 4:
        models = Path(argv[1])
        geometries = [Path(a) for a in argv[2:] if a.endswith(".json")]
        datasets = [Path(a) for a in argv[2:] if not a.endswith(".json")]
        (models / "provenance.json").write_text(json.dumps(bundle(models, geometries, datasets), indent=1) + "\n")
        return 0
    if len(argv) < 2 or argv[0].startswith("--"):
        print(__doc__, file=sys.stderr)
        return 2
    out = {Path(d).name: first_demo(Path(d)) for d in argv[1:]}
    Path(argv[0]).write_text(json.dumps(out, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
