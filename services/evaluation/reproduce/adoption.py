"""``bivla reproduce --adopt STAGE=CHECKPOINT``: a finished ``bivla train`` run counted as one
of the reproduction's training stages, so a model trained by hand with the recipe is not
trained a second time (on this CPU a training is about an hour).

A run is adopted only when nothing the stage's key names differs:

* the checkpoint's model and training configurations give the stage's recipe
  (:func:`~services.evaluation.reproduce.training.recipe`), and its variant, encoder, steps,
  batch and seed are the stage's; it reached its last step;
* it read the stage's demonstrations: the datasets its ``config.json`` names hold the same
  states, actions and tasks, byte for byte, as the stage's collections in ``OUT``
  (:func:`~services.evaluation.reproduce.provenance.demonstrations_hash`; collected first when
  ``OUT`` lacks them). The videos are not compared: before the recorder encoded on one thread,
  the same frames could encode to other bytes.

The weights are copied into ``OUT/checkpoints/<model>`` (the evaluations read them there) and
the stage's record is written as a training's would be, with the checkpoint it came from and
its own training time (the train log's, less pauses such as a resume).
"""

from __future__ import annotations

import itertools
import json
import shutil
import statistics
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, Final

from bivla.errors import BivlaError
from services.evaluation.reproduce.plan import ModelPlan, Settings
from services.evaluation.reproduce.provenance import demonstrations_hash, weights_hash
from services.evaluation.reproduce.records import normalise
from services.evaluation.reproduce.training import configs_recipe, train_command

COPIED: Final = ("config.json", "model.safetensors", "stats.json", "train_log.jsonl", "loss.png")
"""What of a checkpoint folder is copied (not its optimizer state: an adopted run is done)."""
MAX_CONFIG_BYTES: Final = 1 << 20
"""Largest ``config.json`` read (ours are a few KiB)."""
MAX_LOG_BYTES: Final = 64 << 20
"""Largest ``train_log.jsonl`` read (a row per 10 steps: 8000 steps are about 0.1 MiB)."""
PAUSE_FACTOR: Final = 10.0
"""A gap between two train-log rows longer than this many times their median is a pause."""


ABSENT: Final = "absent"
"""How a field one recipe lacks is written (a field added later, at its old value)."""


class AdoptionError(BivlaError):
    """A checkpoint cannot stand for a training stage; the message says what differs."""


def parse_adoption(text: str) -> tuple[str, Path]:
    """``train/NAME=DIR`` -> ``("train/NAME", Path(DIR))``.

    Raises:
        AdoptionError: no ``=``, or a stage that is not a training.
    """
    stage, sep, folder = text.partition("=")
    if not sep or not folder or not stage.startswith("train/"):
        raise AdoptionError(f"--adopt {text!r}: expected train/MODEL=CHECKPOINT_DIR")
    return stage, Path(folder)


def checkpoint_meta(folder: Path) -> dict[str, Any]:
    """``config.json`` of a checkpoint folder, with its weights there.

    Raises:
        AdoptionError: no readable config or no weights.
    """
    path = folder / "config.json"
    try:
        if path.stat().st_size > MAX_CONFIG_BYTES:
            raise AdoptionError(f"{path}: over {MAX_CONFIG_BYTES} bytes, not a checkpoint's")
        meta = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise AdoptionError(f"{folder}: not a checkpoint ({exc})") from None
    if not isinstance(meta, dict) or not (folder / "model.safetensors").is_file():
        raise AdoptionError(f"{folder}: not a checkpoint (no model.safetensors)")
    for part in ("model", "training", "dataset"):
        if not isinstance(meta.get(part), dict):
            raise AdoptionError(f"{path}: no {part!r} section: not a `bivla train` checkpoint")
    return meta


def log_rows(path: Path) -> list[dict[str, Any]]:
    """The rows of a ``train_log.jsonl`` (``[]``: none there).

    Raises:
        AdoptionError: too large, or a line that is not a JSON object.
    """
    if not path.is_file():
        return []
    if path.stat().st_size > MAX_LOG_BYTES:
        raise AdoptionError(f"{path}: over {MAX_LOG_BYTES} bytes")
    rows = []
    for number, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
        try:
            row = json.loads(line) if line.strip() else {}
        except json.JSONDecodeError:
            raise AdoptionError(f"{path}, line {number}: not JSON") from None
        if not isinstance(row, dict):
            raise AdoptionError(f"{path}, line {number}: not a JSON object")
        rows.append(row)
    return [row for row in rows if row]


def checkpoint_recipe(meta: dict[str, Any]) -> dict[str, Any]:
    """The recipe a checkpoint was trained with, as :func:`.training.recipe` writes a stage's:
    its model and training configurations, defaults filled in.

    Raises:
        AdoptionError: a configuration this code cannot read.
    """
    from services.policy.configuration import PolicyConfig
    from services.policy.errors import PolicyConfigError
    from services.policy.training.config import TrainConfig

    try:
        policy = PolicyConfig.from_dict(dict(meta["model"]))
        training = TrainConfig(**meta["training"])
    except (KeyError, TypeError, PolicyConfigError) as exc:
        raise AdoptionError(f"the checkpoint's configuration cannot be read: {exc}") from None
    return configs_recipe(policy, training)


def differences(
    meta: dict[str, Any], model: ModelPlan, settings: Settings, recipe: dict[str, Any]
) -> list[str]:
    """What makes the checkpoint ``meta`` another training than ``model``'s stage (empty: none),
    each as ``field: checkpoint VALUE, stage VALUE``."""
    training, config = meta["training"], meta["model"]
    wanted = {"model.variant": (config.get("variant"), model.variant),
              "model.encoder": (config.get("encoder"), model.encoder),
              "training.steps": (training.get("steps"), settings.steps),
              "training.batch_size": (training.get("batch_size"), settings.batch_size),
              "training.seed": (training.get("seed"), model.seed),
              "step reached": (meta.get("step"), settings.steps)}  # fmt: skip
    found = [f"{k}: checkpoint {a!r}, stage {b!r}" for k, (a, b) in wanted.items() if a != b]
    have, want = normalise(checkpoint_recipe(meta)), normalise(recipe)
    for part in ("policy", "training"):
        for name in sorted(set(have[part]) | set(want[part])):
            a, b = (side[part].get(name, ABSENT) for side in (have, want))
            if a != b:
                found.append(f"{part}.{name}: checkpoint {a!r}, stage {b!r}")
    return found


def check_demonstrations(meta: dict[str, Any], collections: Sequence[Path]) -> list[Path]:
    """The datasets the checkpoint read (its ``config.json``'s ``dataset.roots``), checked to
    hold the demonstrations of ``collections``, in any order.

    Raises:
        AdoptionError: a root is gone, or the demonstrations differ.
    """
    roots = [Path(str(r)) for r in meta["dataset"].get("roots", [])]
    if len(roots) != len(collections):
        raise AdoptionError(f"the checkpoint read {len(roots)} datasets, the stage "
                            f"{len(collections)}")  # fmt: skip
    gone = [str(r) for r in roots if demonstrations_hash(r) is None]
    if gone:
        raise AdoptionError(f"the checkpoint's datasets are not on this machine: {gone}")
    theirs = sorted(str(demonstrations_hash(r)) for r in roots)
    ours = sorted(str(demonstrations_hash(c)) for c in collections)
    if theirs != ours:
        raise AdoptionError(f"the checkpoint's datasets {[str(r) for r in roots]} hold other "
                            f"demonstrations than {[str(c) for c in collections]}")  # fmt: skip
    return roots


def trained_wall_s(log: Path) -> float:
    """The training's own time from its ``train_log.jsonl`` (rows with a ``time`` in s): the
    gaps between rows, less any over :data:`PAUSE_FACTOR` times their median (a pause).

    Raises:
        AdoptionError: see :func:`log_rows`.
    """
    times = [float(r["time"]) for r in log_rows(log) if isinstance(r.get("time"), int | float)]
    gaps = [b - a for a, b in itertools.pairwise(times) if b >= a]
    if not gaps:
        return 0.0
    limit = PAUSE_FACTOR * statistics.median(gaps)
    return round(sum(g for g in gaps if g <= limit), 1)


def copy_weights(source: Path, target: Path) -> None:
    """Copy the checkpoint ``source`` into ``target`` (the stage's folder in ``OUT``).

    Raises:
        AdoptionError: ``target`` holds other weights.
    """
    if (target / "model.safetensors").is_file():
        if weights_hash(target) != weights_hash(source):
            raise AdoptionError(f"{target} holds other weights: move it away first")
        return
    target.mkdir(parents=True, exist_ok=True)
    for name in COPIED:
        if (source / name).is_file():
            shutil.copy2(source / name, target / name)


def adopted_info(
    meta: dict[str, Any], model: ModelPlan, roots: Sequence[Path], settings: Settings,
    folder: Path, source: Path,
) -> dict[str, Any]:  # fmt: skip
    """What a training stage's record keeps (as :func:`.training.train_model` returns it), for
    a run trained by ``bivla train`` into ``source``."""
    rows = log_rows(source / "train_log.jsonl")
    dataset = meta["dataset"]
    command = train_command(model, roots, settings, source)
    return {"step": meta.get("step"), "loss": rows[-1].get("loss") if rows else None,
            "samples": dataset.get("samples"), "episodes": dataset.get("episodes"),
            "tasks": dataset.get("tasks"),
            "command": f"{command} (adopted from {source} into {folder})"}  # fmt: skip


def adopt(
    stage: str, source: Path, model: ModelPlan, settings: Settings, recipe: dict[str, Any],
    collections: Sequence[Path], folder: Path,
    put: Callable[[str, float, dict[str, Any]], None],
) -> None:  # fmt: skip
    """Check ``source`` against ``model``'s training stage, copy it into ``folder`` and write
    the stage's record with ``put(stage, wall_s, info)``.

    Raises:
        AdoptionError: what differs.
    """
    meta = checkpoint_meta(source)
    found = differences(meta, model, settings, recipe)
    if found:
        raise AdoptionError(f"{source} is not {stage}: " + "; ".join(found))
    roots = check_demonstrations(meta, collections)
    copy_weights(source, folder)
    info = adopted_info(meta, model, roots, settings, folder, source)
    put(stage, trained_wall_s(source / "train_log.jsonl"), info)
