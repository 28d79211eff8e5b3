"""The ``auvlab`` command as a user runs it: subprocesses, exit codes, one-line errors."""

from __future__ import annotations

import subprocess
import sys


def run(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "auvlab", *args], capture_output=True, text=True, timeout=600
    )


def test_help_lists_commands() -> None:
    res = run("--help")
    assert res.returncode == 0
    assert "bench" in res.stdout


def test_unknown_option_exits_2() -> None:
    res = run("bench", "sim", "--no-such-option")
    assert res.returncode == 2


def test_train_bad_steps_exits_2_naming_field(tmp_path) -> None:
    out = tmp_path / "run"
    res = run("train", "--steps", "-3", "--out", str(out))
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith("auvlab: error: steps:")
    assert not out.exists(), "a rejected config must write nothing"


def test_train_config_unknown_key_exits_2(tmp_path) -> None:
    cfg = tmp_path / "bad.toml"
    cfg.write_text('task = "data-collection"\nstepz = 10\n')
    res = run("train", "--config", str(cfg), "--out", str(tmp_path / "run"))
    assert res.returncode == 2
    assert "stepz" in res.stderr and "unknown key" in res.stderr


def test_track_unknown_sea_exits_2(tmp_path) -> None:
    res = run("track", "--sea", "stormy", "--duration", "5", "--out", str(tmp_path / "t"))
    assert res.returncode == 2
    assert "stormy" in res.stderr


def test_render_missing_record_exits_2(tmp_path) -> None:
    res = run("render", str(tmp_path / "nothing.npz"))
    assert res.returncode == 2
    assert "nothing.npz" in res.stderr


def test_tune_unknown_advisor_exits_2(tmp_path) -> None:
    res = run("tune", "--advisor", "gpt", "--out", str(tmp_path / "t"))
    assert res.returncode == 2
    assert "tune.advisor" in res.stderr
    assert not (tmp_path / "t").exists()


def test_policies_lists_every_shipped_policy_from_its_manifest() -> None:
    import json

    from auvlab.rl.zoo import read_manifest

    res = run("policies", "--json")
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    entries = read_manifest().policies
    assert [r["name"] for r in rows] == [e.name for e in entries]
    for r, e in zip(rows, entries, strict=True):
        if "ssn" in e.mean:
            assert r["ssn"].startswith(f"{e.mean['ssn']:.1f} ± ")


def test_rescore_unknown_policy_exits_2_and_writes_nothing() -> None:
    from auvlab.rl.zoo import default_manifest_path

    before = default_manifest_path().read_bytes()
    res = run("rescore-policies", "no-such-policy")
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith("auvlab: error: names:")
    assert default_manifest_path().read_bytes() == before


def test_bench_ab_without_baseline_package_exits_2(tmp_path) -> None:
    res = run("bench", "ab", "--baseline", str(tmp_path), "--rounds", "2")
    assert res.returncode == 2
    assert res.stderr.strip().splitlines()[-1].startswith("auvlab: error: baseline:")
