"""TrainConfig from TOML: bad configs name the field; profiles hold FACTS.md's values."""

from __future__ import annotations

from pathlib import Path

import pytest

from auvlab.config import dump_toml, load_toml
from auvlab.errors import ConfigError
from auvlab.rl.config import TrainConfig, load_train_config, resolve


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "run.toml"
    p.write_text(text)
    return p


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ('task = "data-collection"\nstepz = 10\n', "stepz"),
        ("steps = -5\n", "steps"),
        ("steps = 0\n", "steps"),
        ('steps = "many"\n', "steps"),
        ('learner = "central"\n', "learner"),
        ("n_auvs = 0\n", "n_auvs"),
        ("[weights]\nenergy = \"x\"\n", "weights.energy"),
        ("[hyperparams]\nbatch_size = 0\n", "hyperparams.batch_size"),
        ("[hyperparams]\nlr = 0.1\n", "hyperparams.lr"),
        ('profile = "turbo"\n', "profile"),
        ('controller = "lqr"\n', "controller"),
    ],
)
def test_bad_config_names_field(tmp_path: Path, text: str, field: str) -> None:
    with pytest.raises(ConfigError) as exc:
        load_train_config(_write(tmp_path, text))
    assert exc.value.field == field


def test_paper_profile_is_facts() -> None:
    hp = resolve(TrainConfig()).hyperparams
    assert hp["net_arch"] == [128, 128, 128]
    assert hp["critic_arch"] == [128, 128]
    assert (hp["learning_rate"], hp["gamma"], hp["tau"]) == (1e-3, 0.97, 0.001)
    assert (hp["batch_size"], hp["buffer_size"], hp["policy_delay"]) == (64, 20_000, 2)
    assert (hp["target_policy_noise"], hp["learning_starts"]) == (0.1, 1280)
    assert hp["action_noise_sigma"] > 0.0


def test_resolved_config_round_trips(tmp_path: Path) -> None:
    cfg = load_train_config(_write(tmp_path, (
        'sea = "ves"\nsteps = 1000\nprofile = "fast"\n[weights]\nenergy = 0.2\n'
        "[controller_gains]\nzeta1_yaw = 2.0\n[hyperparams]\nbatch_size = 32\n")))
    assert cfg.hyperparams["batch_size"] == 32 and cfg.hyperparams["updates_per_step"] == 0.5
    kw = cfg.env_kwargs()
    assert kw["weights"] == {"energy": 0.2} and kw["controller_gains"] == {"zeta1_yaw": 2.0}
    p = tmp_path / "again.toml"
    p.write_text(dump_toml(cfg))
    assert load_toml(TrainConfig, p) == cfg


def test_cli_overrides_validate(tmp_path: Path) -> None:
    p = _write(tmp_path, "steps = 100\n")
    assert load_train_config(p, seed=3, sea=None).seed == 3
    with pytest.raises(ConfigError) as exc:
        load_train_config(p, steps=-1)
    assert exc.value.field == "steps"
