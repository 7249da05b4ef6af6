"""Model folders: ``model.json`` + ``model.safetensors`` (weights only; never a pickle).

The core requires one field, ``arch``: the registered architecture that loads the folder (:func:`load_model`).
Every other field belongs to that architecture. Folders written by ``lila train`` carry the fields of
:class:`TrainedFolder`, read here with numpy alone so any architecture's loader can use them.
"""
from __future__ import annotations

import json
import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .bank import ExemplarBank
from .datasets import read_joint_range
from .errors import ConfigError, LilaError
from .jsonfile import read_object
from .model import LatentActionModel

if TYPE_CHECKING:
    from .plugins import Registry
    from .robot import RobotBackend, RobotLimits

log = logging.getLogger("lila.model")

FORMAT = "lila-model/1"
TRAINED_FIELDS = ("arch", "state_dim", "latent_dim", "hidden_dim", "embedding_dim", "state_mean", "state_std",
                  "latent_scale", "data_hz", "windows", "bank")


def read_meta(folder: Path) -> dict[str, Any]:
    """``model.json`` of a folder, with its ``arch`` checked; a LilaError naming the problem otherwise."""
    folder = Path(folder)
    meta_path = folder / "model.json"
    if not meta_path.is_file():
        raise LilaError(f"{folder}: not a model folder (no model.json); train one with `lila train`")
    meta = read_object(meta_path)
    if not isinstance(meta.get("arch"), str) or not meta["arch"]:
        raise LilaError(f"{meta_path}: missing field 'arch' (the architecture that reads the folder)")
    return meta


def load_model(folder: Path, registry: Registry | None = None, where: str = "controller.model") -> LatentActionModel:
    """The model in ``folder``, built by the plugin that registers its ``arch``."""
    from .plugins import registry as active_registry
    from .setups import build_section

    folder = Path(folder)
    meta = read_meta(folder)
    registry = registry or active_registry()
    if registry.find("models", meta["arch"]) is None:
        available = ", ".join(registry.names("models")) or "none installed"
        raise ConfigError(f"{where}: {folder} holds a {meta['arch']!r} model, and no installed plugin registers "
                          f"that architecture (available: {available})")
    section = build_section(registry, where, "models", {"type": meta["arch"], "path": str(folder)})
    try:
        model = section.build()
    except LilaError:
        raise
    except Exception as exc:
        raise LilaError(f"{folder}: the {meta['arch']!r} plugin cannot load it: {type(exc).__name__}: {exc}") from exc
    missing = [a for a in ("state_dim", "latent_dim", "conditioned", "decode") if not hasattr(model, a)]
    if missing:
        raise LilaError(f"{folder}: the {meta['arch']!r} plugin returned no LatentActionModel "
                        f"(missing {', '.join(missing)})")
    return model


def configured_model(folder: Path, where: str = "controller.model") -> LatentActionModel:
    """``load_model`` for a setup's field: any problem with the folder is a ConfigError naming ``where``."""
    try:
        return load_model(folder, where=where)
    except ConfigError:
        raise
    except LilaError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def joints_off(recorded: tuple[list[float], list[float]], limits: RobotLimits) -> list[int]:
    """The joints whose limits differ (by over 1e-3 rad) between a recorded (q_min, q_max) and an arm's."""
    return [j for j in range(len(limits.q_min)) if abs(recorded[0][j] - limits.q_min[j]) > 1e-3
            or abs(recorded[1][j] - limits.q_max[j]) > 1e-3]


def fit_to_arm(model: LatentActionModel, robot: RobotBackend, folder: Path, force: bool,
               where: str = "controller.model") -> None:
    """Refuse ``model`` on ``robot`` unless it drives the robot's joints inside the limits it was recorded with
    (``LatentActionModel.joint_range``); ``force`` drives a model of other limits anyway, with a warning."""
    if robot.dof != model.state_dim:
        raise LilaError(f"the model in {folder} drives {model.state_dim} joints, the robot has {robot.dof}")
    recorded = model.joint_range
    if recorded is None:
        return
    limits = robot.limits()
    off = joints_off(recorded, limits)
    if not off:
        return
    j = off[0]
    why = (f"the model in {folder} was recorded on an arm whose joint limits differ from this robot's (joint "
           f"{j + 1}: [{recorded[0][j]:.4f}, {recorded[1][j]:.4f}] there, [{limits.q_min[j]:.4f}, "
           f"{limits.q_max[j]:.4f}] here; {len(off)} joint(s) differ): its motions were learned inside the other "
           "arm's range")
    if not force:
        raise ConfigError(f"{where}: {why}. Record demonstrations on this arm and train a model for it, or set "
                          f"{where.rsplit('.', 1)[0]}.force=true to drive it anyway")
    log.warning("%s; driven anyway (%s.force)", why, where.rsplit(".", 1)[0])


@dataclass
class TrainedFolder:
    """A folder written by ``lila train``, read back with its fields checked.

    ``normalise``, ``latents`` and ``velocity`` are the conversions every trained decoder applies: states to the
    network's normalised input, the input's [-1, 1] to the training latents' range by ``latent_scale`` (a folder's
    ``stick_map``, when it has one, is its architecture's to apply), and the decoded Δq (which
    spans on average (1 + W) / 2 data steps for windows 1..W) to rad/s, times the folder's ``pace`` gain (set by
    ``lila pace``: one full-deflection speed for every model).
    """

    folder: Path
    meta: dict[str, Any]
    tensors: dict[str, np.ndarray]
    arch: str
    state_dim: int
    latent_dim: int
    hidden_dim: int
    embedding_dim: int
    state_mean: np.ndarray
    state_std: np.ndarray
    latent_scale: np.ndarray
    data_hz: float
    windows: int
    bank: ExemplarBank
    #: the joint limits of the arm the training data came from, or None when the folder does not say
    joint_range: tuple[list[float], list[float]] | None = None
    pace: float = 1.0

    @classmethod
    def read(cls, folder: Path) -> TrainedFolder:
        folder = Path(folder)
        meta = read_meta(folder)
        meta_path, weights = folder / "model.json", folder / "model.safetensors"
        missing = [k for k in TRAINED_FIELDS if k not in meta]
        if missing:
            raise LilaError(f"{meta_path}: missing field(s) {', '.join(missing)}")
        if meta.get("format", FORMAT) != FORMAT:
            raise LilaError(f"{meta_path}: format {meta['format']!r}, expected {FORMAT!r}")
        try:
            dims = {k: int(meta[k]) for k in ("state_dim", "latent_dim", "hidden_dim", "embedding_dim")}
            mean = np.asarray(meta["state_mean"], dtype=np.float32).reshape(dims["state_dim"])
            std = np.asarray(meta["state_std"], dtype=np.float32).reshape(dims["state_dim"])
            scale = np.asarray(meta["latent_scale"], dtype=np.float32).reshape(-1)
            data_hz, windows = float(meta["data_hz"]), int(meta["windows"])
        except (TypeError, ValueError) as exc:
            raise LilaError(f"{meta_path}: malformed field: {exc}") from None
        if not (np.all(np.isfinite(mean)) and np.all(std > 0) and data_hz > 0 and windows >= 1):
            raise LilaError(f"{meta_path}: normalisation, data_hz or windows out of range")
        if scale.shape[0] < dims["latent_dim"] or not np.all(np.isfinite(scale)):
            raise LilaError(f"{meta_path}: latent_scale needs {dims['latent_dim']} finite values")
        bank = ExemplarBank.from_json(meta["bank"])
        if bank.dim != dims["embedding_dim"]:
            raise LilaError(f"{meta_path}: bank embeddings have {bank.dim} dimensions, the model "
                            f"{dims['embedding_dim']}")
        joint_range = read_joint_range(meta, meta_path, dims["state_dim"])
        return cls(folder, meta, read_tensors(weights), meta["arch"], dims["state_dim"], dims["latent_dim"],
                   dims["hidden_dim"], dims["embedding_dim"], mean, std, scale, data_hz, windows, bank, joint_range,
                   pace_gain(meta, meta_path))

    def normalise(self, state: np.ndarray) -> np.ndarray:
        return ((np.atleast_2d(state) - self.state_mean) / self.state_std).astype(np.float32)

    def latents(self, z: np.ndarray) -> np.ndarray:
        z = np.atleast_2d(np.asarray(z, dtype=np.float32))
        return (z[:, : self.latent_dim] * self.latent_scale[: self.latent_dim]).astype(np.float32)

    def velocity(self, delta_q: np.ndarray) -> np.ndarray:
        return np.asarray(delta_q, dtype=np.float64) * (self.data_hz * 2.0 / (1.0 + self.windows) * self.pace)


def pace_gain(meta: dict[str, Any], where: Path) -> float:
    """model.json's ``pace`` gain (1 without one): what ``lila pace`` set so that a full push moves the tool at
    one speed for every model."""
    pace = meta.get("pace")
    try:
        gain = 1.0 if pace is None else float(pace["gain"])
    except (TypeError, KeyError, ValueError):
        gain = math.nan
    if not (math.isfinite(gain) and gain > 0):
        raise LilaError(f"{where}: pace needs a finite gain > 0 ({pace!r})")
    return gain


def read_tensors(path: Path) -> dict[str, np.ndarray]:
    """A safetensors file as numpy arrays, every tensor checked finite."""
    from safetensors import SafetensorError
    from safetensors.numpy import load_file

    if not Path(path).is_file():
        raise LilaError(f"{path}: no weights file")
    try:
        tensors = load_file(str(path))
    except (SafetensorError, OSError, ValueError) as exc:
        raise LilaError(f"{path}: corrupt weights file ({exc})") from None
    bad = [k for k, v in tensors.items() if not np.all(np.isfinite(v))]
    if bad:
        raise LilaError(f"{path}: non-finite weights ({', '.join(bad[:3])})")
    return tensors


def write(folder: Path, tensors: dict[str, np.ndarray], meta: dict[str, Any]) -> Path:
    """Write a model folder: the weights as safetensors, ``meta`` (which must name ``arch``) as model.json."""
    from safetensors.numpy import save_file

    if not isinstance(meta.get("arch"), str):
        raise LilaError("a model folder's model.json needs an 'arch'")
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    save_file({k: np.ascontiguousarray(v) for k, v in tensors.items()}, str(folder / "model.safetensors"))
    return write_meta(folder, meta)


def write_meta(folder: Path, meta: dict[str, Any]) -> Path:
    """(Re)write a model folder's model.json whole, through a temporary file so a failure leaves the old one."""
    tmp = Path(folder) / "model.json.tmp"
    tmp.write_text(json.dumps({"format": FORMAT, **meta}, indent=1) + "\n")
    tmp.replace(Path(folder) / "model.json")
    return Path(folder)


def load_bank(source: Path) -> ExemplarBank:
    """The exemplar bank a model folder carries (``bank`` in model.json)."""
    source = Path(source)
    meta_path = source / "model.json" if source.is_dir() else source
    data = read_object(meta_path)
    if "bank" not in data:
        raise LilaError(f"{meta_path}: no exemplar bank ('bank' field)")
    return ExemplarBank.from_json(data["bank"])
