"""Shipped trained policies: a manifest, loading by name, and the one command that retrains them.

Names are ``<task>-<controller>-<sea>`` (``data-collection-s-surface-es``). The manifest,
``auvlab/data/policies/manifest.json``, is ``{"format": "auvlab.PolicyManifest/1",
"policies": [entry, ...]}``, each entry (:class:`PolicyEntry`) saying exactly how the policy was
produced (config, seed, steps, command, versions) and what it scored (its evaluation's mean and
std, and the range ``[min, max]`` of the per-episode scores that a re-evaluation with the
recorded seed must fall in). Policy files sit next to the manifest (``file`` is relative to it).

Retraining every shipped policy is one command, ``auvlab train-shipped`` (all names, into
``src/auvlab/data/policies``), or in Python::

    from auvlab.rl.zoo import train_shipped, SHIPPED
    train_shipped(list(SHIPPED), out="src/auvlab/data/policies")

It trains each with :func:`auvlab.rl.train.train` from :func:`shipped_config` (the ``demo``
TD3 profile: the replay buffer is seeded with demonstrations from a scripted guidance policy,
:mod:`auvlab.rl.scripted`, then TD3 with a behaviour-cloning regulariser), in a run folder
outside the package (``work``, default ``$TMPDIR/auvlab_policy_runs``: checkpoints and
buffers never enter the repository), takes the run's ``best_model.zip`` (best periodic
evaluation) or else ``final_model.zip``, ships only its actor weights
(:func:`~auvlab.rl.agents.save_actors`, ~0.14 MB per learner) as ``<name>.zip`` with the run's
``config.toml`` as ``<name>.toml``, evaluates the shipped file (:data:`EVAL_EPISODES` episodes
from :data:`EVAL_SEED`, and the short :data:`QUICK_EVAL` setting the tests replay) and updates
that name's manifest entry. The update is a read-modify-write under an exclusive ``flock`` of the
folder ``out`` with an atomic rename, so several processes may train disjoint name
lists into the same folder at once (``auvlab train-shipped A B & auvlab train-shipped C D``).
"""

from __future__ import annotations

import fcntl
import json
import os
import shutil
import tempfile
import time
from collections.abc import Sequence
from datetime import UTC, datetime
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import Field

from auvlab.config import StrictModel, dump_toml, validate
from auvlab.errors import ConfigError, DataFileError
from auvlab.rl.agents import Learners, load_learners
from auvlab.rl.config import TrainConfig, resolve, with_overrides

__all__ = [
    "paper_config",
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
    "rescore_shipped",
    "QUICK_EVAL",
]

MANIFEST_FORMAT = "auvlab.PolicyManifest/1"

#: Policies Table II (data collection: Ideal, and S-surface, PID, PVS under ES and VES) and
#: Fig. 6 (both tasks, S-surface, ES) need; values: training steps. The paper's Ideal row has no
#: sea state, so Ideal is trained under ES only. Sized for ~9 min each on the 2-core reference
#: machine (~250 env steps/s with 0.5 updates per step per learner and 2 learners, after a
#: scripted warm-up); on a slower draw of it ~25 min (~95 env steps/s, measured 2026-12-15).
SHIPPED: dict[str, int] = {
    "data-collection-ideal-es": 130_000,
    **{f"data-collection-{c}-{s}": 130_000 for c in ("s-surface", "pid", "pvs")
       for s in ("es", "ves")},
    "target-tracking-s-surface-es": 130_000,
}

#: Evaluation behind every manifest score.
EVAL_EPISODES = 10
EVAL_SEED = 12345
#: The short evaluation the tests replay (one episode of ``episode_s`` seconds from ``seed``).
QUICK_EVAL: dict[str, Any] = {"episodes": 1, "episode_s": 200.0, "seed": EVAL_SEED}


class QuickEval(StrictModel):
    """A short deterministic evaluation and its scores (what a CI test can afford)."""

    episodes: int = Field(ge=1)
    episode_s: float = Field(gt=0.0)
    seed: int = Field(ge=0)
    mean: dict[str, float] = Field(default_factory=dict)
    score_range: dict[str, tuple[float, float]] = Field(default_factory=dict)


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
    wall_s: float | None = Field(None, description="training wall time [s]")
    shipped_from: str = Field("final_model.zip", description="which model of the run, and when")
    file_bytes: int | None = Field(None, description="size of the shipped archive [bytes]")
    eval_seed: int = EVAL_SEED
    eval_episodes: int = EVAL_EPISODES
    mean: dict[str, float] = Field(default_factory=dict, description="evaluation means")
    std: dict[str, float] = Field(default_factory=dict, description="evaluation stds")
    score_range: dict[str, tuple[float, float]] = Field(
        default_factory=dict, description="metric -> [min, max] over the evaluation episodes"
    )
    quick: QuickEval | None = Field(None, description="the short evaluation tests replay")
    scored_with: dict[str, str] | None = Field(
        None, description="versions of a rescoring after training (auvlab rescore-policies): "
                          "the scores are this code's, the file is unchanged")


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
    """The TrainConfig a shipped name is trained with: 2 AUVs, 8 batched envs, the ``demo``
    profile with the scripted warm-up, an evaluation every 10 000 steps (4 episodes).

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
                    steps=steps or SHIPPED.get(name, 130_000), seed=seed, profile="demo",
                    warmup="scripted", n_envs=8, eval_every=10_000, eval_episodes=4,
                    checkpoint_every=20_000, keep_checkpoints=1,
                ))
    raise ConfigError("policy", f"{name!r} is not <task>-<controller>-<sea>")


def paper_config(name: str, steps: int | None = None, seed: int = 0) -> TrainConfig:
    """What ``auvlab reproduce --full`` trains a shipped name with: the paper's algorithm and
    budget (plain TD3, uniform warm-up, no demonstrations, the authors' hyper-parameters
    (``paper`` profile): one update per environment step per learner), evaluated and
    checkpointed every 50 000 steps. The steps are collected from 8 batched environments
    instead of the authors' one: the same number of steps and updates and the same update-to-data
    ratio, in less wall time, because a batched step of 8 environments costs far less than 8
    single steps (``auvlab bench train``: ``paper_budget`` against ``paper_budget/1env``).

    Raises:
        ConfigError: the name does not parse as ``<task>-<controller>-<sea>``.
    """
    return with_overrides(shipped_config(name, steps=steps, seed=seed), profile="paper",
                          warmup="random", hyperparams={}, n_envs=8, eval_every=50_000,
                          checkpoint_every=50_000)


def _range(rows: list[dict[str, float]]) -> dict[str, tuple[float, float]]:
    return {k: (min(r[k] for r in rows), max(r[k] for r in rows)) for k in rows[0]}


def _update_manifest(mpath: Path, entry: PolicyEntry,
                     fields: dict[str, Any] | None = None) -> Manifest:
    """Replace ``entry.name``'s entry, or with ``fields`` set only those fields of the entry on
    disk (``entry`` itself where there is none): read-modify-write under an exclusive lock."""
    from auvlab.rl.evaluate import atomic_write_text

    fd = os.open(mpath.parent, os.O_RDONLY)  # lock the folder: no lock file to ship
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        manifest = read_manifest(mpath) if mpath.is_file() else Manifest()
        entries = {e.name: e for e in manifest.policies}
        if fields is not None:
            entry = entries.get(entry.name, entry).model_copy(update=fields)
        entries[entry.name] = entry
        manifest = Manifest(policies=sorted(entries.values(), key=lambda e: e.name))
        atomic_write_text(mpath, json.dumps(manifest.model_dump(mode="json"), indent=2) + "\n")
    finally:
        fcntl.flock(fd, fcntl.LOCK_UN)
        os.close(fd)
    return manifest


def train_shipped(names: Sequence[str], out: str | Path, *, steps: int | None = None,
                  seed: int = 0, work: str | Path | None = None) -> Manifest:
    """Train, evaluate and register shipped policies; update ``out/manifest.json``.

    Args:
        names: policy names (``list(SHIPPED)`` for all).
        out: folder of the manifest and the policy files (the package's
            ``src/auvlab/data/policies`` to update the shipped set).
        steps: training budget override (default: :data:`SHIPPED`'s).
        seed: training seed.
        work: folder for the full run folders (default ``$TMPDIR/auvlab_policy_runs``).

    Returns:
        The manifest after the last update (entries for other names are kept).
    """
    from auvlab.rl.agents import save_actors
    from auvlab.rl.evaluate import atomic_write_text
    from auvlab.rl.train import train, versions

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    work = Path(work) if work is not None else Path(tempfile.gettempdir()) / "auvlab_policy_runs"
    mpath = out / "manifest.json"
    manifest = read_manifest(mpath) if mpath.is_file() else Manifest()
    for name in names:
        cfg = shipped_config(name, steps, seed)
        run = work / name
        if run.exists():
            shutil.rmtree(run)
        t0 = time.perf_counter()
        res = train(cfg, run)
        wall = time.perf_counter() - t0
        best = run / "best_model.zip"
        if best.is_file():
            src = (f"best_model.zip (periodic evaluation at step "
                   f"{res.summary.get('best_eval_step')}, score "
                   f"{res.summary.get('best_eval_score')})")
        else:
            best, src = run / "final_model.zip", f"final_model.zip (step {res.steps})"
        dst = out / f"{name}.zip"
        save_actors(load_learners(best), dst)
        atomic_write_text(out / f"{name}.toml", dump_toml(cfg))
        entry = PolicyEntry(
            name=name, file=dst.name, task=cfg.task, controller=cfg.controller,
            sea=cfg.sea, n_auvs=cfg.n_auvs, seed=cfg.seed, steps=cfg.steps,
            config=cfg.model_dump(mode="json"),
            command=f"auvlab train-shipped {name} --seed {seed}"
                    + (f" --steps {steps}" if steps else "")
                    + f"  (= auvlab.rl.zoo.train_shipped([{name!r}], out=..., steps={steps!r}, "
                      f"seed={seed}))",
            versions=versions(), wall_s=round(wall, 1), shipped_from=src,
            file_bytes=dst.stat().st_size, **_scores(cfg, dst, EVAL_EPISODES, EVAL_SEED),
        )
        manifest = _update_manifest(mpath, entry)
    return manifest


def _scores(cfg: TrainConfig, file: Path, episodes: int, seed: int) -> dict[str, Any]:
    """The manifest's score fields for the policy archive ``file`` trained with ``cfg``:
    ``episodes`` evaluation episodes from ``seed``, and the :data:`QUICK_EVAL` replay."""
    from auvlab.rl.evaluate import play_episodes

    shipped = load_learners(file)  # score exactly what ships
    rows, mean, std, _ = play_episodes(cfg, episodes, seed, shipped)
    q = dict(QUICK_EVAL)
    q_rows, q_mean, _, _ = play_episodes(with_overrides(cfg, episode_s=q["episode_s"]),
                                         q["episodes"], q["seed"], shipped)
    return {"mean": mean, "std": std, "score_range": _range(rows),
            "quick": QuickEval(**q, mean=q_mean, score_range=_range(q_rows))}


def rescore_shipped(names: Sequence[str] | None = None,
                    manifest: str | Path | None = None) -> Manifest:
    """Re-evaluate shipped policies on this code and rewrite their scores (not their files).

    For a change that moves the simulation's numbers (a faster polynomial rounds differently,
    say): the policy files stay as trained, the 10-episode scores and the quick replay that the
    tests check are measured again, and ``scored_with`` records the versions that measured them.

    Args:
        names: policy names (default: every entry of the manifest).
        manifest: the manifest file (default: the package's).

    Returns:
        The manifest after the last update.
    """
    from auvlab.rl.train import versions

    mpath = Path(manifest) if manifest is not None else default_manifest_path()
    current = read_manifest(mpath)
    entries = {e.name: e for e in current.policies}
    todo = list(entries) if names is None else list(names)
    unknown = sorted(set(todo) - set(entries))
    if unknown:
        raise ConfigError("names", f"not in {mpath}: {', '.join(unknown)}")
    # every config and file is checked before the first write
    cfgs = {n: validate(TrainConfig, entries[n].config, prefix=f"{n}.config") for n in todo}
    for n in todo:
        if not (mpath.parent / entries[n].file).is_file():
            raise DataFileError(str(mpath.parent / entries[n].file), "policy file missing")
    stamp = {**versions(), "date": datetime.now(UTC).strftime("%Y-%m-%d")}
    for n in todo:
        e = entries[n]
        scores = _scores(cfgs[n], mpath.parent / e.file, e.eval_episodes, e.eval_seed)
        current = _update_manifest(mpath, e, fields={**scores, "scored_with": stamp})
    return current
