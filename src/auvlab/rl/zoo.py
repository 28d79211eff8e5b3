"""Shipped trained policies: a manifest, loading by name, and the one command that retrains them.

Names are ``<task>-<controller>-<sea>`` (``data-collection-s-surface-es``). The manifest,
``auvlab/data/policies/manifest.json``, is ``{"format": "auvlab.PolicyManifest/1",
"policies": [entry, ...]}``, each entry (:class:`PolicyEntry`) saying exactly how the policy was
produced (config, seed, steps, command, versions) and what it scored (its evaluation's mean and
std, and the range ``[min, max]`` of the per-episode scores that a re-evaluation with the
recorded seed must fall in). Policy files sit next to the manifest (``file`` is relative to it).

Retraining every shipped policy is one call (``auvlab train-shipped`` in the CLI)::

    from auvlab.rl.zoo import train_shipped, SHIPPED
    train_shipped(list(SHIPPED), out="src/auvlab/data/policies")

It trains each with :func:`auvlab.rl.train.train` from :func:`shipped_config`, evaluates it
with :func:`auvlab.rl.evaluate.evaluate`, copies ``final_model.zip`` and ``config.toml`` into
``out`` and rewrites the manifest with the measured scores.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import Field

from auvlab.config import StrictModel, dump_toml, validate
from auvlab.errors import ConfigError, DataFileError
from auvlab.rl.agents import Learners, load_learners
from auvlab.rl.config import TrainConfig, resolve

__all__ = [
    "MANIFEST_FORMAT",
    "PolicyEntry",
    "Manifest",
    "SHIPPED",
    "default_manifest_path",
    "read_manifest",
    "policy_name",
    "load_policy",
    "shipped_config",
    "train_shipped",
]

MANIFEST_FORMAT = "auvlab.PolicyManifest/1"

#: Policies Table II (data collection, every controller, ES and VES) and Fig. 6 (both tasks,
#: S-surface) need; values: training steps.
SHIPPED: dict[str, int] = {
    **{f"data-collection-{c}-{s}": 200_000 for c in ("s-surface", "pid", "pvs", "ideal")
       for s in ("es", "ves")},
    "target-tracking-s-surface-es": 200_000,
}

#: Evaluation behind every manifest score.
EVAL_EPISODES = 10
EVAL_SEED = 12345


class PolicyEntry(StrictModel):
    """One shipped policy."""

    name: str = Field(description="<task>-<controller>-<sea>")
    file: str = Field(description="policy archive, relative to the manifest")
    task: str
    controller: str
    sea: str
    n_auvs: int = Field(ge=1)
    seed: int = Field(ge=0)
    steps: int = Field(gt=0)
    config: dict[str, Any] = Field(description="the resolved TrainConfig")
    command: str = Field(description="the command that produced it")
    versions: dict[str, str] = Field(default_factory=dict)
    eval_seed: int = EVAL_SEED
    eval_episodes: int = EVAL_EPISODES
    mean: dict[str, float] = Field(default_factory=dict, description="evaluation means")
    std: dict[str, float] = Field(default_factory=dict, description="evaluation stds")
    score_range: dict[str, tuple[float, float]] = Field(
        default_factory=dict, description="metric -> [min, max] over the evaluation episodes"
    )


class Manifest(StrictModel):
    """The manifest file."""

    format: str = MANIFEST_FORMAT
    policies: list[PolicyEntry] = Field(default_factory=list)


def default_manifest_path() -> Path:
    """``auvlab/data/policies/manifest.json`` inside the installed package."""
    return Path(str(resources.files("auvlab").joinpath("data/policies/manifest.json")))


def read_manifest(path: str | Path | None = None) -> Manifest:
    """Read and validate a manifest (an absent default manifest reads as empty).

    Raises:
        DataFileError: the file is unreadable or not JSON.
        ConfigError: an entry is invalid (the field is named, ``policies.0.seed``).
    """
    p = Path(path) if path is not None else default_manifest_path()
    if not p.is_file():
        if path is None:
            return Manifest()
        raise DataFileError(str(p), "manifest not found")
    try:
        doc = json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise DataFileError(str(p), f"not valid JSON ({exc})") from None
    m = validate(Manifest, doc)
    if m.format != MANIFEST_FORMAT:
        raise ConfigError("format", f"expected {MANIFEST_FORMAT!r}, got {m.format!r}")
    return m


def policy_name(task: str, controller: str, sea: str) -> str:
    """``<task>-<controller>-<sea>``."""
    return f"{task}-{controller}-{sea}"


def load_policy(name: str, manifest: str | Path | None = None
                ) -> tuple[Learners, TrainConfig]:
    """The shipped policy ``name`` and the config it was trained with.

    Raises:
        ConfigError: no such name (the known ones are listed).
        DataFileError: the policy file is missing or unreadable.
    """
    mpath = Path(manifest) if manifest is not None else default_manifest_path()
    m = read_manifest(manifest)
    for e in m.policies:
        if e.name == name:
            cfg = validate(TrainConfig, e.config, prefix=f"{name}.config")
            return load_learners(mpath.parent / e.file), cfg
    known = ", ".join(e.name for e in m.policies) or "none shipped yet (see train_shipped)"
    raise ConfigError("policy", f"unknown policy {name!r}; known: {known}")


def shipped_config(name: str, steps: int | None = None, seed: int = 0) -> TrainConfig:
    """The TrainConfig a shipped name is trained with (the ``fast`` profile, 2 AUVs).

    Raises:
        ConfigError: the name does not parse as ``<task>-<controller>-<sea>``.
    """
    for task in ("data-collection", "target-tracking"):
        if name.startswith(task + "-"):
            rest = name[len(task) + 1:]
            controller, _, sea = rest.rpartition("-")
            if controller and sea:
                return resolve(TrainConfig(
                    task=task, controller=controller, sea=sea,  # type: ignore[arg-type]
                    steps=steps or SHIPPED.get(name, 200_000), seed=seed, profile="fast",
                    n_envs=8, eval_every=20_000, eval_episodes=4, checkpoint_every=20_000,
                ))
    raise ConfigError("policy", f"{name!r} is not <task>-<controller>-<sea>")


def train_shipped(names: Sequence[str], out: str | Path, *, steps: int | None = None,
                  seed: int = 0, work: str | Path | None = None) -> Manifest:
    """Train, evaluate and register shipped policies; rewrite ``out/manifest.json``.

    Args:
        names: policy names (``list(SHIPPED)`` for all).
        out: folder of the manifest and the policy files (the package's
            ``src/auvlab/data/policies`` to update the shipped set).
        steps: training budget override (default: :data:`SHIPPED`'s).
        seed: training seed.
        work: folder for the full run folders (default ``out/../policy_runs``).

    Returns:
        The new manifest (entries for other names are kept).
    """
    from auvlab.rl.evaluate import evaluate
    from auvlab.rl.train import train, versions

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(work) if work is not None else out.parent / "policy_runs"
    mpath = out / "manifest.json"
    manifest = read_manifest(mpath) if mpath.is_file() else Manifest()
    entries = {e.name: e for e in manifest.policies}
    for name in names:
        cfg = shipped_config(name, steps, seed)
        run = work / name
        if run.exists():
            shutil.rmtree(run)
        train(cfg, run)
        doc = evaluate(run, episodes=EVAL_EPISODES, seed=EVAL_SEED, out_dir=run / "eval")
        shutil.copyfile(run / "final_model.zip", out / f"{name}.zip")
        (out / f"{name}.toml").write_text(dump_toml(cfg))
        rng = {k: (min(e[k] for e in doc["episodes"]), max(e[k] for e in doc["episodes"]))
               for k in doc["mean"]}
        entries[name] = PolicyEntry(
            name=name, file=f"{name}.zip", task=cfg.task, controller=cfg.controller,
            sea=cfg.sea, n_auvs=cfg.n_auvs, seed=cfg.seed, steps=cfg.steps,
            config=cfg.model_dump(mode="json"),
            command=f"auvlab.rl.zoo.train_shipped([{name!r}], out={str(out)!r}, "
                    f"steps={steps!r}, seed={seed})",
            versions=versions(), mean=doc["mean"], std=doc["std"], score_range=rng,
        )
    manifest = Manifest(policies=sorted(entries.values(), key=lambda e: e.name))
    from auvlab.rl.evaluate import atomic_write_text

    atomic_write_text(mpath, json.dumps(manifest.model_dump(mode="json"), indent=2))
    return manifest

