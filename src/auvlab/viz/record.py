"""The recorded-episode format: what environments write and ``auvlab render`` reads.

One :class:`EpisodeRecord` holds everything needed to draw an episode after the fact: the AUVs'
poses over time, the seabed they flew over and, depending on the task, the sensor nodes and their
service events (data collection), the target, the obstacles and the USV (target tracking), and a
coarse sample of the wave surface. It is saved as a single ``.npz`` file whose arrays are plain
numbers (loaded with ``allow_pickle=False``) plus one JSON entry for the task name, the metadata
and the format version, and it is validated on construction and on load.

Frames and units: positions are NED (x north, y east, z down) in metres, Euler angles are
(phi, theta, psi) in radians (Fossen 2021, Sec. 2.2), times are seconds from the episode start.
The seabed is a regular grid: ``seabed_depth[j, i]`` is the depth (positive down, m) at
``(seabed_x[i], seabed_y[j])``.
"""

from __future__ import annotations

import json
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from auvlab.errors import AuvlabError, DataFileError

__all__ = [
    "EpisodeRecord",
    "RecordError",
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "RECORD_FILENAME",
    "load_record",
]

FORMAT_NAME = "auvlab.EpisodeRecord"
"""Value of ``header["format"]`` in every saved record."""
FORMAT_VERSION = 1
"""Bumped whenever a field changes meaning; :meth:`EpisodeRecord.load` refuses newer files."""
RECORD_FILENAME = "episode.npz"
"""File name an environment writes inside a run folder; ``auvlab render RUN`` looks for it."""

_HEADER_KEY = "header_json"
_F64 = NDArray[np.float64]
_I64 = NDArray[np.int64]
ArrayLike = Any  # numbers or arrays that numpy accepts


class RecordError(AuvlabError, ValueError):
    """An :class:`EpisodeRecord` field has the wrong shape, type or value.

    Args:
        field: name of the offending field (``"pos"``).
        message: what is wrong, with the expected shape where one applies.
    """

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}")


# Array fields in save order: (name, dtype kind, required).
_ARRAY_FIELDS: tuple[tuple[str, type, bool], ...] = (
    ("t", np.float64, True),
    ("pos", np.float64, True),
    ("euler", np.float64, True),
    ("seabed_x", np.float64, True),
    ("seabed_y", np.float64, True),
    ("seabed_depth", np.float64, True),
    ("commands", np.float64, False),
    ("nodes", np.float64, False),
    ("service_t", np.float64, False),
    ("service_node", np.int64, False),
    ("service_auv", np.int64, False),
    ("obstacles", np.float64, False),
    ("target", np.float64, False),
    ("usv", np.float64, False),
    ("wave_t", np.float64, False),
    ("wave_x", np.float64, False),
    ("wave_y", np.float64, False),
    ("wave_eta", np.float64, False),
)


@dataclass(frozen=True, eq=False)
class EpisodeRecord:
    """One recorded episode (immutable; arrays are read-only copies).

    Attributes:
        task: task name, e.g. ``"data_collection"`` or ``"target_tracking"``.
        t: (T,) sample times [s], strictly increasing.
        pos: (T, N, 3) AUV positions, NED [m].
        euler: (T, N, 3) AUV Euler angles (phi, theta, psi) [rad].
        seabed_x: (nx,) north coordinates of the seabed grid [m], increasing.
        seabed_y: (ny,) east coordinates of the seabed grid [m], increasing.
        seabed_depth: (ny, nx) seabed depth, positive down [m].
        commands: (T, N, C) actuator commands, or None; their names are ``command_names``.
        command_names: (C,) names and units of the command channels, e.g. ``"delta_r [rad]"``.
        nodes: (M, 3) sensor-node positions, NED [m], or None.
        service_t: (S,) times of node services [s] (empty when no node was served).
        service_node: (S,) index into ``nodes`` of each service.
        service_auv: (S,) index of the AUV that made each service.
        obstacles: (K, 3) vertical cylinders as rows (x north [m], y east [m], radius [m]), or None.
        target: (T, 3) target positions, NED [m], or None.
        usv: (T, 2) USV positions on the surface (x north, y east) [m], or None.
        wave_t: (Tw,) times of the wave-surface samples [s], or None.
        wave_x: (gx,) north coordinates of the wave sample grid [m], or None.
        wave_y: (gy,) east coordinates of the wave sample grid [m], or None.
        wave_eta: (Tw, gy, gx) surface elevation eta, positive up [m], or None.
        metadata: JSON-serialisable dict (config, seed, controller, sea, ...).
    """

    task: str
    t: _F64
    pos: _F64
    euler: _F64
    seabed_x: _F64
    seabed_y: _F64
    seabed_depth: _F64
    commands: _F64 | None = None
    command_names: tuple[str, ...] = ()
    nodes: _F64 | None = None
    service_t: _F64 | None = None
    service_node: _I64 | None = None
    service_auv: _I64 | None = None
    obstacles: _F64 | None = None
    target: _F64 | None = None
    usv: _F64 | None = None
    wave_t: _F64 | None = None
    wave_x: _F64 | None = None
    wave_y: _F64 | None = None
    wave_eta: _F64 | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name, dtype, required in _ARRAY_FIELDS:
            value = getattr(self, name)
            if value is None:
                if required:
                    raise RecordError(name, "is required")
                continue
            object.__setattr__(self, name, _frozen_array(name, value, dtype))
        if self.nodes is not None and self.service_t is None:
            empty_f = np.zeros(0)
            empty_i = np.zeros(0, dtype=np.int64)
            for name, empty in (
                ("service_t", empty_f),
                ("service_node", empty_i),
                ("service_auv", empty_i),
            ):
                empty.setflags(write=False)
                object.__setattr__(self, name, empty)
        object.__setattr__(self, "command_names", tuple(str(c) for c in self.command_names))
        try:
            meta = json.loads(json.dumps(self.metadata))
        except (TypeError, ValueError) as exc:
            raise RecordError("metadata", f"must be JSON-serialisable ({exc})") from None
        object.__setattr__(self, "metadata", meta)
        _validate(self)

    # ---------------------------------------------------------------- derived quantities
    @property
    def n_steps(self) -> int:
        """Number of time samples T."""
        return int(self.t.shape[0])

    @property
    def n_auv(self) -> int:
        """Number of AUVs N."""
        return int(self.pos.shape[1])

    @property
    def synthetic(self) -> bool:
        """True when the record was made by :func:`auvlab.viz.synthetic.synthetic_record`."""
        return bool(self.metadata.get("synthetic", False))

    def seabed_at(self, x: ArrayLike, y: ArrayLike) -> _F64:
        """Seabed depth at arbitrary points by bilinear interpolation (clamped at the edges).

        Args:
            x: north coordinates [m], any shape.
            y: east coordinates [m], same shape as ``x``.

        Returns:
            Depth, positive down [m], with the shape of ``x``.
        """
        return bilinear(self.seabed_x, self.seabed_y, self.seabed_depth, x, y)

    def served_by(self, time: float) -> NDArray[np.bool_]:
        """(M,) whether each node had been served at least once by ``time`` [s]."""
        if self.nodes is None:
            return np.zeros(0, dtype=bool)
        served = np.zeros(self.nodes.shape[0], dtype=bool)
        assert self.service_t is not None and self.service_node is not None
        served[self.service_node[self.service_t <= time]] = True
        return served

    # ---------------------------------------------------------------- file format
    def save(self, path: str | Path) -> Path:
        """Write the record as one compressed ``.npz`` (numeric arrays + a JSON header).

        Args:
            path: destination; ``.npz`` is appended when the name lacks it.

        Returns:
            The path written.
        """
        p = Path(path)
        if p.suffix != ".npz":
            p = p.with_name(p.name + ".npz")
        p.parent.mkdir(parents=True, exist_ok=True)
        header = {
            "format": FORMAT_NAME,
            "version": FORMAT_VERSION,
            "task": self.task,
            "command_names": list(self.command_names),
            "metadata": self.metadata,
        }
        text = json.dumps(header, sort_keys=True)
        arrays: dict[str, NDArray[Any]] = {_HEADER_KEY: np.array(text)}
        for name, _, _ in _ARRAY_FIELDS:
            value = getattr(self, name)
            if value is not None:
                arrays[name] = value
        np.savez_compressed(p, **arrays)
        return p

    @classmethod
    def load(cls, path: str | Path) -> EpisodeRecord:
        """Read and validate a record written by :meth:`save`.

        Raises:
            DataFileError: the file is missing, not an ``.npz``, lacks a key, or has a field of
                the wrong shape; the message names the file and the field.
        """
        p = Path(path)
        if not p.is_file():
            raise DataFileError(str(p), "episode record not found")
        try:
            with np.load(p, allow_pickle=False) as npz:
                contents = {k: npz[k] for k in npz.files}
        except (zipfile.BadZipFile, ValueError, OSError, EOFError) as exc:
            raise DataFileError(str(p), f"not a readable .npz episode record ({exc})") from None
        header = _read_header(p, contents)
        kwargs: dict[str, Any] = {
            "task": header["task"],
            "command_names": tuple(header.get("command_names", ())),
            "metadata": header.get("metadata", {}),
        }
        for name, _, required in _ARRAY_FIELDS:
            if name in contents:
                kwargs[name] = contents[name]
            elif required:
                raise DataFileError(str(p), f"missing key {name!r} (an EpisodeRecord needs it)")
        unknown = sorted(set(contents) - {n for n, _, _ in _ARRAY_FIELDS} - {_HEADER_KEY})
        if unknown:
            raise DataFileError(str(p), f"unknown keys {unknown} (written by a newer auvlab?)")
        try:
            return cls(**kwargs)
        except RecordError as exc:
            raise DataFileError(str(p), str(exc)) from None


def load_record(path: str | Path) -> EpisodeRecord:
    """Shorthand for :meth:`EpisodeRecord.load`."""
    return EpisodeRecord.load(path)


def bilinear(gx: _F64, gy: _F64, values: _F64, x: ArrayLike, y: ArrayLike) -> _F64:
    """Bilinear interpolation on a regular grid, clamped to the grid's edges.

    Args:
        gx: (nx,) increasing coordinates along the second axis of ``values``.
        gy: (ny,) increasing coordinates along the first axis of ``values``.
        values: (ny, nx) samples.
        x: query coordinates along ``gx``, any shape.
        y: query coordinates along ``gy``, same shape as ``x``.

    Returns:
        Interpolated values with the shape of ``x``.
    """
    xq = np.clip(np.asarray(x, dtype=np.float64), gx[0], gx[-1])
    yq = np.clip(np.asarray(y, dtype=np.float64), gy[0], gy[-1])
    i = np.clip(np.searchsorted(gx, xq, side="right") - 1, 0, gx.size - 2)
    j = np.clip(np.searchsorted(gy, yq, side="right") - 1, 0, gy.size - 2)
    fx = (xq - gx[i]) / (gx[i + 1] - gx[i])
    fy = (yq - gy[j]) / (gy[j + 1] - gy[j])
    v00, v01 = values[j, i], values[j, i + 1]
    v10, v11 = values[j + 1, i], values[j + 1, i + 1]
    return (1 - fy) * ((1 - fx) * v00 + fx * v01) + fy * ((1 - fx) * v10 + fx * v11)


def _frozen_array(name: str, value: Any, dtype: type) -> NDArray[Any]:
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        raise RecordError(name, f"must be numeric, got dtype {arr.dtype}")
    if dtype is np.int64 and arr.dtype.kind == "f":
        if arr.size and not np.all(arr == np.round(arr)):
            raise RecordError(name, "must hold integers")
    out = np.array(arr, dtype=dtype, copy=True)
    out.setflags(write=False)
    return out


def _read_header(p: Path, contents: dict[str, NDArray[Any]]) -> dict[str, Any]:
    if _HEADER_KEY not in contents:
        raise DataFileError(str(p), f"missing key {_HEADER_KEY!r}: not an auvlab episode record")
    raw = contents[_HEADER_KEY]
    if raw.shape != () or raw.dtype.kind != "U":
        raise DataFileError(str(p), f"{_HEADER_KEY!r} must be one JSON string")
    try:
        header = json.loads(str(raw))
    except json.JSONDecodeError as exc:
        raise DataFileError(str(p), f"{_HEADER_KEY!r} is not valid JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != FORMAT_NAME:
        raise DataFileError(str(p), f"header format is not {FORMAT_NAME!r}")
    version = header.get("version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise DataFileError(
            str(p),
            f"format version {version!r} is not supported (this auvlab reads <= "
            f"{FORMAT_VERSION}); upgrade auvlab",
        )
    if not isinstance(header.get("task"), str):
        raise DataFileError(str(p), "header lacks the task name")
    return header


def _shape_error(name: str, arr: NDArray[Any], expected: str) -> RecordError:
    return RecordError(name, f"expected shape {expected}, got {tuple(arr.shape)}")


def _check_shape(
    name: str, arr: NDArray[Any] | None, expected: tuple[int | None, ...], text: str
) -> None:
    if arr is None:
        return
    ok = arr.ndim == len(expected) and all(
        e is None or s == e for s, e in zip(arr.shape, expected, strict=True)
    )
    if not ok:
        raise _shape_error(name, arr, text)


def _validate(r: EpisodeRecord) -> None:
    """Check every shape against T, N and the grids; raise :class:`RecordError` on the first."""
    if not r.task:
        raise RecordError("task", "must be a non-empty string")
    _check_shape("t", r.t, (None,), "(T,)")
    T = r.t.shape[0]
    if T < 1:
        raise RecordError("t", "needs at least one sample")
    if T > 1 and not np.all(np.diff(r.t) > 0):
        raise RecordError("t", "must be strictly increasing")
    _check_shape("pos", r.pos, (T, None, 3), f"(T={T}, N, 3)")
    N = r.pos.shape[1]
    if N < 1:
        raise RecordError("pos", "needs at least one AUV")
    _check_shape("euler", r.euler, (T, N, 3), f"(T={T}, N={N}, 3)")
    _check_shape("seabed_x", r.seabed_x, (None,), "(nx,)")
    _check_shape("seabed_y", r.seabed_y, (None,), "(ny,)")
    nx, ny = r.seabed_x.shape[0], r.seabed_y.shape[0]
    _check_shape("seabed_depth", r.seabed_depth, (ny, nx), f"(ny={ny}, nx={nx})")
    for name, g in (("seabed_x", r.seabed_x), ("seabed_y", r.seabed_y)):
        if g.size < 2 or not np.all(np.diff(g) > 0):
            raise RecordError(name, "needs at least 2 strictly increasing values")
    if r.commands is not None:
        _check_shape("commands", r.commands, (T, N, None), f"(T={T}, N={N}, C)")
        if r.command_names and len(r.command_names) != r.commands.shape[2]:
            raise RecordError("command_names", f"expected {r.commands.shape[2]} names")
    _validate_nodes(r, N)
    _check_shape("obstacles", r.obstacles, (None, 3), "(K, 3) rows of (x, y, radius)")
    if r.obstacles is not None and np.any(r.obstacles[:, 2] <= 0):
        raise RecordError("obstacles", "radii (column 2) must be positive")
    _check_shape("target", r.target, (T, 3), f"(T={T}, 3)")
    _check_shape("usv", r.usv, (T, 2), f"(T={T}, 2)")
    _validate_waves(r)
    for name, _, _ in _ARRAY_FIELDS:
        arr = getattr(r, name)
        if arr is not None and not np.all(np.isfinite(arr)):
            raise RecordError(name, "contains NaN or infinite values")


def _validate_nodes(r: EpisodeRecord, N: int) -> None:
    services = (r.service_t, r.service_node, r.service_auv)
    if r.nodes is None:
        if any(s is not None and s.size for s in services):
            raise RecordError("service_t", "service events need nodes")
        return
    _check_shape("nodes", r.nodes, (None, 3), "(M, 3)")
    M = r.nodes.shape[0]
    if any(s is None for s in services):
        raise RecordError("service_t", "service_t, service_node and service_auv go together")
    assert r.service_t is not None and r.service_node is not None and r.service_auv is not None
    _check_shape("service_t", r.service_t, (None,), "(S,)")
    S = r.service_t.shape[0]
    _check_shape("service_node", r.service_node, (S,), f"(S={S},)")
    _check_shape("service_auv", r.service_auv, (S,), f"(S={S},)")
    if S and (r.service_node.min() < 0 or r.service_node.max() >= M):
        raise RecordError("service_node", f"indices must lie in [0, {M})")
    if S and (r.service_auv.min() < 0 or r.service_auv.max() >= N):
        raise RecordError("service_auv", f"indices must lie in [0, {N})")


def _validate_waves(r: EpisodeRecord) -> None:
    parts = (r.wave_t, r.wave_x, r.wave_y, r.wave_eta)
    if all(p is None for p in parts):
        return
    if any(p is None for p in parts):
        raise RecordError("wave_eta", "wave_t, wave_x, wave_y and wave_eta go together")
    assert r.wave_t is not None and r.wave_x is not None and r.wave_y is not None
    _check_shape("wave_t", r.wave_t, (None,), "(Tw,)")
    _check_shape("wave_x", r.wave_x, (None,), "(gx,)")
    _check_shape("wave_y", r.wave_y, (None,), "(gy,)")
    tw, gx, gy = r.wave_t.shape[0], r.wave_x.shape[0], r.wave_y.shape[0]
    _check_shape("wave_eta", r.wave_eta, (tw, gy, gx), f"(Tw={tw}, gy={gy}, gx={gx})")
