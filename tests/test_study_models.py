"""Several models per method: `--model-seeds K` runs the bundled model and seed-1 .. seed-(K-1) of each learned
method given without a model; the same label again with another folder is another model of that method."""
from __future__ import annotations

import argparse
from pathlib import Path

import pytest
from lila_study.commands import _models_per_method
from lila_study.study import Method

from lila_core import ConfigError
from lila_core.cli.common import load_plugins


def _args(tmp_path: Path, k: int) -> argparse.Namespace:
    return argparse.Namespace(scene="breakfast", model_seeds=k, models_dir=str(tmp_path))


def _seed(tmp_path: Path, k: int, controller: str) -> None:
    (tmp_path / f"seed-{k}" / controller).mkdir(parents=True)
    (tmp_path / f"seed-{k}" / controller / "model.json").write_text("{}")


def test_model_seeds_k_gives_k_models_of_each_learned_method(tmp_path):
    registry = load_plugins(report=False).registry
    for k in (1, 2):
        for controller in ("lila", "nolang"):
            _seed(tmp_path, k, controller)
    methods = _models_per_method(registry, [Method.parse("lila"), Method.parse("nolang"), Method.parse("endeff")],
                                 _args(tmp_path, 3))
    assert [(m.label, m.seed, m.model) for m in methods] == [
        ("lila", 0, None), ("lila", 1, tmp_path / "seed-1" / "lila"), ("lila", 2, tmp_path / "seed-2" / "lila"),
        ("nolang", 0, None), ("nolang", 1, tmp_path / "seed-1" / "nolang"),
        ("nolang", 2, tmp_path / "seed-2" / "nolang"), ("endeff", 0, None)]  # end-effector control has no model


def test_a_missing_model_seed_says_how_to_train_it(tmp_path):
    registry = load_plugins(report=False).registry
    _seed(tmp_path, 1, "lila")
    with pytest.raises(ConfigError, match="make model-seeds SEEDS=3"):
        _models_per_method(registry, [Method.parse("lila")], _args(tmp_path, 3))


def test_the_same_label_again_is_another_model_of_that_method(tmp_path):
    registry = load_plugins(report=False).registry
    args = _args(tmp_path, 1)
    methods = _models_per_method(registry, [Method.parse("l:lila=a"), Method.parse("l:lila=b")], args)
    assert [(m.label, m.seed, m.model) for m in methods] == [("l", 0, Path("a")), ("l", 1, Path("b"))]
    with pytest.raises(ConfigError, match="labels of different methods must differ"):
        _models_per_method(registry, [Method.parse("l:lila=a"), Method.parse("l:nolang=b")], args)
    with pytest.raises(ConfigError, match="the same model"):
        _models_per_method(registry, [Method.parse("l:lila=a"), Method.parse("l:lila=a")], args)


def test_lila_study_model_seeds_without_the_models_exits_2(cli, tmp_path):
    res = cli("lila", "study", "--scene", "breakfast", "--method", "lila", "--model-seeds", "2", "--models-dir",
              str(tmp_path / "none"), "--users", "1")
    assert res.returncode == 2 and "make model-seeds SEEDS=2" in res.stderr, res.stderr
