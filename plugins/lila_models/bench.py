"""``lila bench train``: the vectorised trainer against a per-sample pipeline on the same data.

The per-sample pipeline is the shape of the original code: one dataset object per (demonstration, utterance,
window), one ``__getitem__`` per sample, a DataLoader collating batches of 1024, FiLM computed per sample. It
trains the same network on the same samples, so the two differ only in how the work is organised.
"""
from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np
import torch
from torch.utils.data import ConcatDataset, DataLoader
from torch.utils.data import Dataset as TorchDataset

from lila_core import ConfigError
from lila_core.cli.common import EXIT_OK, print_json
from lila_core.datasets import Dataset, Demo

from .train import Recipe, Trainer, split_by_demo


class OneStream(TorchDataset):
    """Samples of one (demonstration, utterance, window), built one at a time."""

    def __init__(self, demo: Demo, embedding: torch.Tensor, window: int, noise: np.ndarray, trainer: Trainer):
        self.q, self.embedding, self.window, self.noise = demo.q.astype(np.float32), embedding, window, noise
        self.mean, self.std, self.scale = trainer.mean, trainer.std, trainer.action_scale

    def __len__(self) -> int:
        return max(0, len(self.q) - self.window)

    def __getitem__(self, i: int):  # type: ignore[no-untyped-def]
        noisy = torch.from_numpy(self.q[i] + self.noise[i])
        action = torch.from_numpy(self.q[i + self.window]) - noisy
        return (noisy - self.mean) / self.std, self.embedding, action


def per_sample_loader(demos: list[Demo], trainer: Trainer, recipe: Recipe, batch: int) -> DataLoader:
    bank = trainer.bank
    key = {(u, t): i for i, (u, t) in enumerate(zip(bank.utterances, bank.tasks))}
    rng = np.random.default_rng(recipe.seed)
    streams = []
    for d in demos:
        noise = rng.normal(0, recipe.noise_std, size=d.q.shape).astype(np.float32)
        for u in d.utterances:
            emb = trainer.embeddings[key[(u, d.task)]]
            streams += [OneStream(d, emb, w, noise, trainer) for w in range(1, recipe.effective_windows() + 1)]
    return DataLoader(ConcatDataset(streams), batch_size=batch, shuffle=True,
                      generator=torch.Generator().manual_seed(recipe.seed))


def run_per_sample(trainer: Trainer, loader: DataLoader, seconds: float | None, epochs: int | None) -> dict:
    net, opt, r = trainer.net, trainer.opt, trainer.recipe
    net.train()
    seen, t0 = 0, time.perf_counter()
    for _ in range(epochs or 1_000_000):
        for s, emb, a in loader:
            recon, zero = net.losses(s.unsqueeze(1), (a * trainer.action_scale).unsqueeze(1), a.unsqueeze(1), emb, 1)
            loss = recon + r.zaug_weight * zero
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            seen += len(s)
            if seconds is not None and time.perf_counter() - t0 > seconds:
                break
        if seconds is not None and time.perf_counter() - t0 > seconds:
            break
    elapsed = time.perf_counter() - t0
    return {"samples": seen, "seconds": elapsed, "samples_per_s": seen / elapsed, "val_loss": trainer.validate()}


#: where the original release's ``data/`` folder is looked for when ``--data`` is not given, in order: $LILA_DATA,
#: the README's clone, and the developers' shared copy
RELEASE_PLACES = ("data/lila-release/data", "../shared/lila-data")


def default_release() -> Path | None:
    places = [os.environ["LILA_DATA"]] if os.environ.get("LILA_DATA") else list(RELEASE_PLACES)
    for root in places:
        if (path := Path(root) / "lila-demonstrations-mturk").is_dir():
            return path
    return None


def load_data(path: str | None) -> Dataset:
    src = Path(path) if path else default_release()
    if src is None:
        raise ConfigError("--data: no dataset given and no release found: clone https://github.com/siddk/lila into "
                          "data/lila-release (see the README), or set LILA_DATA to its data/ folder")
    return Dataset.load(src)  # a dataset folder, or the release's own (its format is the data plugin's)


def bench_train(args: argparse.Namespace) -> int:
    from .banks import dataset_bank

    torch.set_num_threads(args.threads)
    t0 = time.perf_counter()
    dataset = load_data(args.data)
    bank = dataset_bank(dataset, args.grounding, "default")
    recipe = Recipe(arch=args.arch, epochs=args.epochs, seed=0)
    trainer = Trainer(dataset, bank, recipe)
    build_s = time.perf_counter() - t0
    trained = trainer.run(progress=True)
    m = trained.metrics
    result = {"arch": args.arch, "samples_per_s": m["samples_per_s"], "samples_per_epoch": m["samples_per_epoch"],
              "epoch_s": m["seconds"] / m["epochs"], "epochs": m["epochs"], "build_s": build_s,
              "train_loss": m["train_loss"], "val_loss": m["val_loss"]}
    if args.reference_seconds > 0 or args.reference_epochs > 0:
        constant = Recipe(arch=args.arch, epochs=max(1, args.reference_epochs), seed=0, schedule="constant")
        reference = Trainer(dataset, bank, constant)
        train_demos, _ = split_by_demo(dataset, constant.val_fraction)
        loader = per_sample_loader(train_demos, reference, constant, 1024)
        if args.reference_epochs > 0:
            ref = run_per_sample(reference, loader, None, args.reference_epochs)
            result["reference_val_loss"] = ref["val_loss"]
            result["reference_epochs"] = args.reference_epochs
        else:
            ref = run_per_sample(reference, loader, args.reference_seconds, None)
        result.update({"reference_samples_per_s": ref["samples_per_s"],
                       "speedup": m["samples_per_s"] / ref["samples_per_s"],
                       "reference_full_recipe_hours": m["samples_per_epoch"] * 20 / ref["samples_per_s"] / 3600})
    if args.json:
        print_json(result)
    else:
        for k, v in result.items():
            print(f"{k}: {v:.4g}" if isinstance(v, float) else f"{k}: {v}")
    return EXIT_OK
