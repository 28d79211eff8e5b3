"""EpisodeRecord: construction checks, .npz round trip, and clear errors for bad files."""

from __future__ import annotations

import json
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
from viz_helpers import dc_record, tt_record

from auvlab.errors import AuvlabError, DataFileError
from auvlab.viz.record import (
    FORMAT_NAME,
    FORMAT_VERSION,
    EpisodeRecord,
    RecordError,
    bilinear,
    load_record,
)


def _minimal(**over: object) -> EpisodeRecord:
    T, N = 5, 2
    kw: dict[str, object] = {
        "task": "data_collection",
        "t": np.arange(T, dtype=float),
        "pos": np.zeros((T, N, 3)),
        "euler": np.zeros((T, N, 3)),
        "seabed_x": np.array([0.0, 10.0, 20.0]),
        "seabed_y": np.array([0.0, 10.0]),
        "seabed_depth": np.full((2, 3), 40.0),
    }
    kw.update(over)
    return EpisodeRecord(**kw)  # type: ignore[arg-type]


def _assert_equal(a: EpisodeRecord, b: EpisodeRecord) -> None:
    for f in fields(EpisodeRecord):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            assert isinstance(vb, np.ndarray), f.name
            assert va.dtype == vb.dtype and va.shape == vb.shape, f.name
            np.testing.assert_array_equal(va, vb, err_msg=f.name)
        else:
            assert va == vb, f.name


@pytest.mark.parametrize("task", ["data_collection", "target_tracking"])
def test_round_trip_is_exact(tmp_path: Path, task: str) -> None:
    rec = dc_record() if task == "data_collection" else tt_record()
    path = rec.save(tmp_path / "ep.npz")
    back = load_record(path)
    _assert_equal(rec, back)
    assert back.synthetic and back.metadata["seed"] == 3
    with np.load(path, allow_pickle=False) as npz:  # plain numeric arrays + one JSON string
        assert all(npz[k].dtype.kind in "fiU" for k in npz.files)


def test_minimal_record_round_trip(tmp_path: Path) -> None:
    rec = _minimal(metadata={"controller": "pid", "sea": "VES", "seed": 7})
    back = EpisodeRecord.load(rec.save(tmp_path / "m"))  # .npz appended
    _assert_equal(rec, back)
    assert back.nodes is None and back.target is None and back.wave_eta is None


def test_arrays_are_read_only_copies() -> None:
    pos = np.zeros((5, 2, 3))
    rec = _minimal(pos=pos)
    pos[0, 0, 0] = 99.0
    assert rec.pos[0, 0, 0] == 0.0
    with pytest.raises(ValueError):
        rec.pos[0, 0, 0] = 1.0


@pytest.mark.parametrize(
    ("over", "field", "text"),
    [
        ({"pos": np.zeros((4, 2, 3))}, "pos", "expected shape (T=5, N, 3), got (4, 2, 3)"),
        ({"euler": np.zeros((5, 3, 3))}, "euler", "(T=5, N=2, 3)"),
        ({"seabed_depth": np.zeros((3, 2))}, "seabed_depth", "(ny=2, nx=3)"),
        ({"t": np.array([0.0, 1, 1, 2, 3])}, "t", "strictly increasing"),
        ({"target": np.zeros((5, 2))}, "target", "(T=5, 3)"),
        ({"usv": np.zeros((5, 3))}, "usv", "(T=5, 2)"),
        ({"obstacles": np.array([[1.0, 2.0, -1.0]])}, "obstacles", "positive"),
        (
            {
                "nodes": np.zeros((3, 3)),
                "service_t": np.array([1.0]),
                "service_node": np.array([5]),
                "service_auv": np.array([0]),
            },
            "service_node",
            "[0, 3)",
        ),
        ({"wave_eta": np.zeros((2, 2, 2))}, "wave_eta", "go together"),
        ({"pos": np.full((5, 2, 3), np.nan)}, "pos", "NaN"),
        ({"metadata": {"f": object()}}, "metadata", "JSON"),
        ({"pos": np.array([["a"] * 3] * 10).reshape(5, 2, 3)}, "pos", "numeric"),
    ],
)
def test_bad_fields_name_the_field(over: dict[str, object], field: str, text: str) -> None:
    with pytest.raises(RecordError) as info:
        _minimal(**over)
    assert info.value.field == field
    assert text in str(info.value)
    assert isinstance(info.value, AuvlabError)


def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(DataFileError, match="episode record not found"):
        load_record(tmp_path / "nope.npz")


def test_not_an_npz(tmp_path: Path) -> None:
    p = tmp_path / "bad.npz"
    p.write_text("hello")
    with pytest.raises(DataFileError, match="not a readable .npz"):
        load_record(p)


def test_missing_key_is_named(tmp_path: Path) -> None:
    p = tt_record().save(tmp_path / "ep.npz")
    with np.load(p) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "pos"}
    np.savez(p, **arrays)
    with pytest.raises(DataFileError, match="missing key 'pos'") as info:
        load_record(p)
    assert str(p) in str(info.value)


def test_wrong_shape_is_named(tmp_path: Path) -> None:
    p = tt_record().save(tmp_path / "ep.npz")
    with np.load(p) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["target"] = arrays["target"][:, :2]
    np.savez(p, **arrays)
    with pytest.raises(DataFileError, match=r"target: expected shape \(T=120, 3\), got \(120, 2\)"):
        load_record(p)


def test_pickled_object_arrays_are_refused(tmp_path: Path) -> None:
    p = tt_record().save(tmp_path / "ep.npz")
    with np.load(p) as npz:
        arrays = {k: npz[k] for k in npz.files}
    arrays["t"] = np.array([{"x": 1}], dtype=object)
    np.savez(p, **arrays)
    with pytest.raises(DataFileError, match="not a readable .npz"):
        load_record(p)


def _rewrite_header(p: Path, **changes: object) -> None:
    with np.load(p) as npz:
        arrays = {k: npz[k] for k in npz.files}
    header = json.loads(str(arrays["header_json"]))
    header.update(changes)
    arrays["header_json"] = np.array(json.dumps(header))
    np.savez(p, **arrays)


def test_header_checks(tmp_path: Path) -> None:
    p = tt_record().save(tmp_path / "ep.npz")
    _rewrite_header(p, version=FORMAT_VERSION + 1)
    with pytest.raises(DataFileError, match="not supported"):
        load_record(p)
    _rewrite_header(p, version=FORMAT_VERSION, format="something else")
    with pytest.raises(DataFileError, match=FORMAT_NAME):
        load_record(p)
    with np.load(p) as npz:
        arrays = {k: npz[k] for k in npz.files if k != "header_json"}
    np.savez(p, **arrays)
    with pytest.raises(DataFileError, match="not an auvlab episode record"):
        load_record(p)


def test_unknown_keys_are_refused(tmp_path: Path) -> None:
    p = tt_record().save(tmp_path / "ep.npz")
    with np.load(p) as npz:
        arrays = {k: npz[k] for k in npz.files}
    np.savez(p, extra=np.zeros(3), **arrays)
    with pytest.raises(DataFileError, match=r"unknown keys \['extra'\]"):
        load_record(p)


def test_bilinear_is_exact_on_planes() -> None:
    gx, gy = np.array([0.0, 1.0, 3.0]), np.array([0.0, 2.0])
    X, Y = np.meshgrid(gx, gy)
    values = 2.0 * X - 0.5 * Y + 1.0
    x, y = np.array([0.3, 2.2, 1.0]), np.array([1.7, 0.4, 2.0])
    np.testing.assert_allclose(bilinear(gx, gy, values, x, y), 2 * x - 0.5 * y + 1, atol=1e-12)
    assert bilinear(gx, gy, values, 10.0, -5.0) == pytest.approx(values[0, -1])  # clamped


def test_served_by_counts_first_service() -> None:
    rec = dc_record()
    assert rec.service_t is not None and rec.service_t.size > 0
    t_first = float(rec.service_t.min())
    assert not rec.served_by(t_first - 0.5).any()
    assert rec.served_by(t_first).sum() >= 1
    assert rec.served_by(1e9).sum() == len(set(rec.service_node.tolist()))
