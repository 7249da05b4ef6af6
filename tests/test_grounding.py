"""The sbert grounding with the real embedded model: retrieval, refusal, and `lila ground`."""
from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import LILA_DATA
from lila_cross2d.language import ANNOTATIONS, REQUESTS
from lila_sbert.bankio import bank_from_dataset
from lila_sbert.embedder import Embedder, get_embedder
from lila_sbert.grounding import SbertConfig, SbertGrounding

from lila_core.datasets import Dataset, Demo

REAL = LILA_DATA / "lila-demonstrations-mturk"
# what participants typed in the paper's user study (its Table 1), and requests outside the five tasks
TYPED = {"yellow in purple": "pick-banana", "bring basket to center of pan": "pick-fruit-basket",
         "go to the left side of the cream bowl, go down, grab the cereal bowl, and place it on the try":
             "pick-cereal",
         "pick up the cup of marbles and pour them into the cereal bowl": "pour-cereal",
         "pick up the clear cup with marbles in it and pour it in the black mug with the coffee beans in it":
             "pour-coffee",
         "put the banana in the basket": "pick-banana", "grab the bowl and put it on the tray": "pick-cereal"}
OUTSIDE = ["make me a sandwich", "open the door", "turn on the tv", "wash the dishes", "call my daughter"]


@pytest.fixture(scope="module")
def cross_grounding():
    demos = [Demo(t, np.zeros((3, 2)), list(u)) for t, u in ANNOTATIONS.items()]
    bank = bank_from_dataset(Dataset(demos, 20.0))
    return SbertGrounding(SbertConfig(min_similarity=0.4), bank=bank)


def test_embeddings_are_real_and_unit_norm():
    e = get_embedder().embed(["put the banana in the basket", "place the banana into the basket", "stock prices"])
    assert e.shape == (3, 384) and np.allclose(np.linalg.norm(e, axis=1), 1.0, atol=1e-5)
    assert e[0] @ e[1] > 0.8 > e[0] @ e[2] + 0.5  # paraphrases close, unrelated text far


def test_cache_reuses_vectors_without_loading_the_model():
    texts = ["go up to the top", "go left"]
    first = get_embedder().embed(texts)
    fresh = Embedder("default")  # a new process would start like this
    assert np.array_equal(fresh.embed(texts), first) and fresh.model is None


def test_held_out_requests_ground_to_their_task(cross_grounding):
    results = [(task, r) for task, requests in REQUESTS.items() for r in cross_grounding.ground_many(requests)]
    correct = sum(r.accepted and r.task == task for task, r in results)
    # sentence embeddings are weak on direction words ("right side" lands near "left side"), which is why
    # the session shows the retrieved exemplar: most requests still land on their own task
    assert correct >= 0.85 * len(results)
    for _, r in results:
        assert r.alternatives[0][0] == r.exemplar and r.alternatives[0][2] >= r.alternatives[-1][2]


def test_out_of_domain_is_refused(cross_grounding):
    for text in ("make me a sandwich", "what time is it", "", "   "):
        r = cross_grounding.ground(text)
        assert not r.accepted, r


@pytest.mark.skipif(not REAL.is_dir(), reason="real LILA release not present")
def test_real_release_grounding(tmp_path, cli):
    """Held-out utterances people typed (the paper's Table 1) ground to their task; other requests are refused."""
    assert cli("lila", "import-lila", str(REAL), "--out", str(tmp_path / "ds")).returncode == 0
    res = cli("lila", "ground", "--model", str(tmp_path / "ds"), "--json",
              input="\n".join([*TYPED, *OUTSIDE]) + "\n", timeout=300)
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    for row in rows[: len(TYPED)]:
        assert row["accepted"] and row["task"] == TYPED[row["utterance"]], row
    for row in rows[len(TYPED):]:
        assert not row["accepted"], row
