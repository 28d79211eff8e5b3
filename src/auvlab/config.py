"""Validated configuration: pydantic models per module, loadable from TOML.

Every run is a pure function of a config and a seed. Each module declares its own model (a
subclass of :class:`StrictModel`) next to the code it configures; this module holds only the
shared base class and the TOML loading that turns validation failures into a
:class:`~auvlab.errors.ConfigError` naming the field.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict, ValidationError

from auvlab.errors import ConfigError

__all__ = ["StrictModel", "validate", "load_toml", "dump_toml", "first_error"]

M = TypeVar("M", bound=BaseModel)


class StrictModel(BaseModel):
    """Base of every auvlab config: unknown keys are errors, values are frozen after validation."""

    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


def first_error(exc: ValidationError, prefix: str = "") -> ConfigError:
    """Turn pydantic's first error into a :class:`ConfigError` that names the dotted field."""
    err = exc.errors()[0]
    loc = ".".join(str(p) for p in err.get("loc", ()))
    field = ".".join(p for p in (prefix, loc) if p) or "<root>"
    msg = err.get("msg", "invalid value")
    if err.get("type") == "extra_forbidden":
        msg = "unknown key"
    return ConfigError(field, msg)


def validate(model: type[M], data: dict[str, Any], prefix: str = "") -> M:
    """Validate ``data`` against ``model``; raise :class:`ConfigError` naming the bad field."""
    try:
        return model.model_validate(data)
    except ValidationError as exc:
        raise first_error(exc, prefix) from None


def load_toml(model: type[M], path: str | Path) -> M:
    """Load and validate a TOML file; a missing or malformed file raises :class:`ConfigError`."""
    p = Path(path)
    try:
        data = tomllib.loads(p.read_text())
    except FileNotFoundError:
        raise ConfigError(str(p), "file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(str(p), f"not valid TOML ({exc})") from None
    return validate(model, data)


def dump_toml(model: BaseModel) -> str:
    """The TOML text of a validated config (what a run folder records as its resolved config)."""
    import tomli_w

    return tomli_w.dumps(model.model_dump(mode="json", exclude_none=True))
