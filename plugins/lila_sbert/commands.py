"""``lila ground`` and ``lila filter-annotations``."""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from lila_core import ConfigError, LilaError
from lila_core import annotations as ann
from lila_core.cli.common import EXIT_OK, print_json

from .bankio import load_bank
from .filtering import select_workers, worker_scores
from .grounding import SbertConfig, SbertGrounding


def ground(args: argparse.Namespace) -> int:
    utterances = args.utterances or [line.strip() for line in sys.stdin if line.strip()]
    if not utterances:
        raise ConfigError("no utterances: give them as arguments or one per line on stdin")
    if not Path(args.model).exists():
        raise ConfigError(f"--model: {args.model} does not exist (a model folder, or a dataset folder)")
    try:
        bank = load_bank(Path(args.model), args.embedding_model)
    except ConfigError:
        raise
    except LilaError as exc:  # the folder given holds no bank: a usage error, as it is for lila-run
        raise ConfigError(f"--model: {exc}") from None
    config = SbertConfig(model=args.embedding_model, bank=Path(args.model), min_similarity=args.min_similarity,
                         top_k=args.top_k)
    results = SbertGrounding(config, bank=bank).understand_many(utterances)
    rows = [{"utterance": r.utterance, "exemplar": r.exemplar, "task": r.task, "similarity": round(r.similarity, 4),
             "accepted": r.accepted, "kind": r.kind, "reason": r.reason,
             "alternatives": [{"exemplar": e, "task": t, "similarity": round(s, 4)} for e, t, s in r.alternatives]}
            for r in results]
    if args.json:
        print_json(rows)
        return EXIT_OK
    for r in rows:
        if r["accepted"]:
            print(f"{r['utterance']!r} -> {r['task']}: {r['exemplar']!r} (similarity {r['similarity']:.2f})")
        elif r["reason"]:
            print(f"{r['utterance']!r} -> refused: {r['reason']}")
        else:
            nearest = f"nearest {r['task']}: {r['exemplar']!r}, {r['similarity']:.2f}" if r["exemplar"] else "empty"
            print(f"{r['utterance']!r} -> refused, please rephrase ({nearest})")
    return EXIT_OK


def filter_annotations(args: argparse.Namespace) -> int:
    rows = ann.read(Path(args.file))
    if not rows:
        raise ConfigError(f"{args.file}: no annotations")
    from .embedder import get_embedder

    embeddings = get_embedder(args.embedding_model).embed([r.utterance for r in rows])
    scores = worker_scores(rows, embeddings)
    kept, removed = select_workers(scores, args.keep_workers)
    if args.json:
        print_json({"removed_workers": removed, "kept_workers": sorted(kept),
                    "scores": {w: round(s, 6) for w, s in sorted(scores.items())}})
        return EXIT_OK
    keep = set(kept)
    for r in rows:
        if r.worker in keep:
            sys.stdout.write(json.dumps({"worker": r.worker, "task": r.task, "utterance": r.utterance}) + "\n")
    return EXIT_OK


def add(cli) -> None:  # type: ignore[no-untyped-def]
    p = cli.add_command("ground", help="ground utterances to the nearest training exemplar",
                        description="Embeds each utterance (arguments, or one per line on stdin) and retrieves "
                                    "the nearest exemplar of a model's bank; below --min-similarity it is refused. "
                                    "Questions and negated requests are refused before retrieval, as in a "
                                    "session (where a typed 'stop' is STOP).")
    p.add_argument("utterances", nargs="*", metavar="UTTERANCE")
    p.add_argument("--model", required=True, metavar="DIR", help="model folder (or a dataset folder)")
    p.add_argument("--min-similarity", type=float, default=0.4, help="refuse below this cosine similarity")
    p.add_argument("--top-k", type=int, default=3, help="alternatives to report")
    p.add_argument("--embedding-model", default="default", help="sentence-transformers model (default: embedded)")
    p.add_argument("--json", action="store_true", help="a JSON list on stdout")
    p.set_defaults(handler=ground)

    f = cli.add_command("filter-annotations", help="drop noisy crowd workers (Algorithm 1 of the appendix)",
                        description="Scores each worker by the mean cosine distance of their utterances to each "
                                    "task's mean embedding and keeps the K least noisy. Input: JSON lines "
                                    "{\"worker\", \"task\", \"utterance\"} or the release's full-annotations.txt.")
    f.add_argument("file")
    f.add_argument("--keep-workers", type=int, required=True, metavar="K", help="how many workers to keep")
    f.add_argument("--embedding-model", default="default")
    f.add_argument("--json", action="store_true", help="removed workers and scores as JSON (else: kept rows)")
    f.set_defaults(handler=filter_annotations)
