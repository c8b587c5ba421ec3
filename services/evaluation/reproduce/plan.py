"""What ``bivla reproduce`` runs: the paper's training configurations (its Table I) as data.

Datasets: Two-Target and Two-Source with ``demos`` demonstrations per condition (paper: 3 Up +
3 Down) and Mix, one per condition of both tasks (paper: 4 in all; with ``--quick`` the
per-task datasets already hold exactly that, so Mix trains on them). Models:

* Bi-ACT on each task's data (no language);
* Bi-VLA with the offline encoder (MiniLM, bundled) on each task's data: our stand-in where
  the paper's encoder weights are not on the machine (no paper row);
* Bi-VLA (DistilBERT) on Two-Target and Bi-VLA (SigLIP) on each task, when their weights are
  found the way the language service finds them (otherwise skipped, with the reason);
* Bi-VLA Mix on the Mix data, with SigLIP when present, else MiniLM.

Models trained on Two-Source are evaluated on Two-Source and Three-ball (unseen distractors);
Mix on all three tasks.

Beyond the paper, with ``Settings.curve``: the demonstrations curve, Bi-VLA (MiniLM) on
Two-Target trained on each number of demonstrations per condition it names (the point at
``demos`` is the per-task model itself), evaluated on Two-Target only.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field, replace
from typing import Any, Final

from bivla.errors import ConfigError
from services.policy.runtime.names import RUNTIMES

TWO_TARGET: Final = "two-target"
TWO_SOURCE: Final = "two-source"
THREE_BALL: Final = "three-ball"
COLLECT_SEEDS: Final = {TWO_TARGET: 0, TWO_SOURCE: 0, "mix": 500}
"""First collection seed of each dataset (slots add 1000 each: see
services.recorder.collection.collect)."""
EVAL_SEED: Final = 10_000
"""First evaluation seed: away from every demonstration's seed."""

MAX_CURVE_DEMOS: Final = 100
"""Most demonstrations per condition of a curve point (a collection slot's seeds span 1000)."""

QUICK_MODEL: Final[dict[str, Any]] = dict(
    image_size=(32, 18),
    chunk_size=10,
    dim_model=32,
    n_heads=2,
    dim_feedforward=64,
    n_encoder_layers=1,
    n_decoder_layers=1,
    n_vae_encoder_layers=1,
    latent_dim=8,
    dropout=0.0,
    pretrained=False,
)
"""The tiny model of ``--quick`` (as the policy tests' tiny config): seconds to train."""


@dataclass(frozen=True)
class DatasetPlan:
    """Demonstrations to collect into ``datasets/<name>``: ``per_condition`` successful demos
    of every condition of every task, from seed ``seed``."""

    name: str
    tasks: tuple[str, ...]
    per_condition: int
    seed: int


@dataclass(frozen=True)
class ModelPlan:
    """A training configuration.

    Attributes:
        name: checkpoint folder ``checkpoints/<name>``. method: its row label in our tables.
        paper_method: the paper's row it is compared with (``None``: the paper has none).
        variant: ``bi-act`` or ``bi-vla``. encoder: text encoder (``None`` for bi-act).
        datasets: the :class:`DatasetPlan` names it trains on. tasks: evaluated on.
        scope: the paper's "training scope" words. note: said beside its results.
        seed: its training seed (its name ends in ``-seed-N`` for N > 0: :func:`seeded_name`).
        curve: demonstrations per condition of a point of the demonstrations curve (``None``:
            one of the paper's configurations; the curve's point at ``Settings.demos`` is the
            per-task model, whose ``curve`` is ``None`` too).
    """

    name: str
    method: str
    paper_method: str | None
    variant: str
    encoder: str | None
    datasets: tuple[str, ...]
    tasks: tuple[str, ...]
    scope: str
    note: str = ""
    seed: int = 0
    curve: int | None = None

    @property
    def configuration(self) -> str:
        """The configuration's name, the same for each of its seeds."""
        return self.name.removesuffix(f"-seed-{self.seed}") if self.seed else self.name


def seeded_name(name: str, seed: int) -> str:
    """A configuration's checkpoint name for training seed ``seed``: ``name`` for seed 0 (the
    names records had before there were seeds), ``name-seed-N`` otherwise."""
    return name if seed == 0 else f"{name}-seed-{seed}"


@dataclass(frozen=True)
class Settings:
    """The knobs of a reproduction (stored in the manifest with every stage).

    Attributes:
        quick: the CI-sized version. demos: demonstrations per condition and task. trials:
        evaluation trials per condition. steps, batch_size: training. time_limit: sim s per
        trial (``None``: the task's 20 s). swap: also run the instruction swap on Two-Target.
        workers: evaluation worker processes (0: in this process). model: PolicyConfig fields
        that differ from the defaults (``QUICK_MODEL`` with ``--quick``). seeds: the training
        seeds, one model of every configuration each (the recipe's spread across runs).
        threads: torch threads of each training (1 leaves a core to the rest of the machine).
        jobs: trainings at once, each in a process of its own (1: in this process, one after
        the other; 2 with one thread each suits a 2-core machine). How the run goes, not what
        it trains: no record depends on it. curve: demonstrations per condition of the
        demonstrations curve's points (empty: no curve; see the module docstring). runtime:
        the evaluations' inference runtime (``bivla eval --runtime``; ``--quick``: torch,
        which spares the tiny models their OpenVINO exports). How the run goes, like jobs: no
        record depends on it.
    """

    quick: bool = False
    demos: int = 3
    # the paper ran 10 per condition; a claim here rests on >= 50 (its interval ~ +-14 points)
    trials: int = 50
    # bivla train's RECIPE_STEPS (a test keeps them equal; this module imports no torch)
    steps: int = 8000
    batch_size: int = 8
    time_limit: float | None = None
    swap: bool = True
    workers: int = 2
    videos: int = 1
    seeds: tuple[int, ...] = (0,)
    threads: int = 1
    jobs: int = 1
    curve: tuple[int, ...] = ()
    runtime: str = "auto"
    model: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        least = {"demos": 1, "trials": 1, "steps": 1, "batch_size": 1, "workers": 0, "threads": 1,
                 "jobs": 1}  # fmt: skip
        for name, low in least.items():
            if getattr(self, name) < low:
                raise ConfigError(f"{name}={getattr(self, name)}: must be at least {low}")
        if self.runtime not in RUNTIMES:
            raise ConfigError(f"runtime={self.runtime!r}: expected one of {list(RUNTIMES)}")
        seeds = self.seeds
        if not seeds or len(set(seeds)) != len(seeds) or any(s < 0 for s in seeds):
            raise ConfigError(f"seeds={list(seeds)}: expected distinct seeds >= 0, at least one")
        curve = self.curve
        if len(set(curve)) != len(curve) or any(n < 1 or n > MAX_CURVE_DEMOS for n in curve):
            raise ConfigError(
                f"curve={list(curve)}: expected distinct demonstrations per condition in "
                f"[1, {MAX_CURVE_DEMOS}]"
            )
        if self.time_limit is not None and not self.time_limit > 0:
            raise ConfigError(f"time_limit={self.time_limit}: must be > 0 sim s (or unset)")

    def curve_points(self) -> tuple[int, ...]:
        """The curve's demonstrations per condition, ascending, ``demos`` among them."""
        return tuple(sorted({*self.curve, self.demos})) if self.curve else ()

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["model"] = {k: list(v) if isinstance(v, tuple) else v for k, v in self.model.items()}
        return data

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> Settings:
        """The settings :meth:`to_json` gave (its lists back to tuples).

        Raises:
            KeyError, TypeError, ValueError, AttributeError: not such a JSON object.
            ConfigError: a value out of its range.
        """
        values = dict(data)
        values["seeds"], values["curve"] = tuple(values["seeds"]), tuple(values.get("curve", ()))
        values["model"] = {k: tuple(v) if isinstance(v, list) else v
                           for k, v in values["model"].items()}  # fmt: skip
        return cls(**values)


def quick_settings(**changes: Any) -> Settings:
    """``--quick``: 1 demo per condition, 1 trial per condition, tiny model, 1 s trials."""
    values: dict[str, Any] = dict(
        quick=True,
        demos=1,
        trials=1,
        steps=10,
        batch_size=4,
        time_limit=1.0,
        swap=False,
        workers=0,
        runtime="torch",
        model=QUICK_MODEL,
    )
    values.update(changes)
    return Settings(**values)


def datasets(settings: Settings) -> list[DatasetPlan]:
    """The datasets to collect."""
    plans = [
        DatasetPlan(t, (t,), settings.demos, COLLECT_SEEDS[t]) for t in (TWO_TARGET, TWO_SOURCE)
    ]
    if not settings.quick:
        plans.append(DatasetPlan("mix", (TWO_TARGET, TWO_SOURCE), 1, COLLECT_SEEDS["mix"]))
    # the same first seed as Two-Target's: each point's demonstrations hold the smaller ones'
    plans += [
        DatasetPlan(curve_name(TWO_TARGET, n), (TWO_TARGET,), n, COLLECT_SEEDS[TWO_TARGET])
        for n in settings.curve_points()
        if n != settings.demos
    ]
    return plans


def curve_name(name: str, demos: int) -> str:
    """A curve point's dataset or model name: ``name`` with its demonstrations per condition."""
    return f"{name}-{demos}-demos"


PER_TASK: Final = (TWO_TARGET, TWO_SOURCE)
EVAL_TASKS: Final = {TWO_TARGET: (TWO_TARGET,), TWO_SOURCE: (TWO_SOURCE, THREE_BALL)}
"""Where a model trained on one task's data is evaluated."""
SCOPES: Final = {TWO_TARGET: "Two-Target", TWO_SOURCE: "Two-Source"}
OURS: Final = "offline encoder, not in the paper"


def _per_task(
    method: str, paper: str | None, encoder: str | None, task: str, note: str = "",
    scope: str | None = None,
) -> ModelPlan:  # fmt: skip
    variant = "bi-act" if encoder is None else "bi-vla"
    name = f"{variant}-{encoder}-{task}" if encoder else f"{variant}-{task}"
    return ModelPlan(name, method, paper, variant, encoder, (task,), EVAL_TASKS[task],
                     scope or SCOPES[task], note)  # fmt: skip


def models(settings: Settings, siglip: bool) -> list[ModelPlan]:
    """One model per training configuration and seed of ``settings.seeds``, in the order of
    the paper's tables (ours inserted), a configuration's seeds together."""
    return [
        replace(config, seed=seed, name=seeded_name(config.name, seed))
        for config in configurations(settings, siglip)
        for seed in settings.seeds
    ]


def configurations(settings: Settings, siglip: bool) -> list[ModelPlan]:
    """The training configurations (seed 0), in the order of the paper's tables."""
    return [
        *(_per_task("Bi-ACT", "Bi-ACT", None, t) for t in PER_TASK),
        *(_per_task("Bi-VLA (MiniLM)", None, "minilm", t, OURS) for t in PER_TASK),
        _per_task(
            "Bi-VLA (DistilBERT)",
            "Bi-VLA (DistilBERT)",
            "distilbert",
            TWO_TARGET,
            scope="Two-Target only",
        ),
        *(_per_task("Bi-VLA (SigLIP)", "Bi-VLA (SigLIP)", "siglip", t) for t in PER_TASK),
        _mix(settings, siglip),
        *(_curve_point(n) for n in settings.curve_points() if n != settings.demos),
    ]


def _curve_point(demos: int) -> ModelPlan:
    """Bi-VLA (MiniLM) on ``demos`` Two-Target demonstrations per condition."""
    plan = _per_task("Bi-VLA (MiniLM)", None, "minilm", TWO_TARGET, OURS)
    data = (curve_name(TWO_TARGET, demos),)
    return replace(plan, name=curve_name(plan.name, demos), datasets=data,
                   method=f"Bi-VLA (MiniLM), {demos} per condition", curve=demos)  # fmt: skip


def _mix(settings: Settings, siglip: bool) -> ModelPlan:
    """Bi-VLA Mix: one policy on both tasks' data (SigLIP when present, else MiniLM)."""
    encoder = "siglip" if siglip else "minilm"
    data = PER_TASK if settings.quick else ("mix",)
    note = "" if siglip else "MiniLM in place of SigLIP (no SigLIP weights found)"
    method = "Bi-VLA (SigLIP-Mix)" if siglip else "Bi-VLA (MiniLM-Mix)"
    return ModelPlan(f"bi-vla-mix-{encoder}", method, "Bi-VLA (SigLIP-Mix)", "bi-vla", encoder,
                     data, (TWO_TARGET, TWO_SOURCE, THREE_BALL), "Two-Target and Two-Source",
                     note)  # fmt: skip
