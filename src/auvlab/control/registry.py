"""The controller registry: name -> factory (STYLE rule 11: a dict, never a string if/elif).

``make_controller("s-surface", yaw={"zeta1": 3.0, ...})`` validates the gains against the
controller's config model and raises :class:`~auvlab.errors.ConfigError` naming the field.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from auvlab.control.ideal import Ideal
from auvlab.control.pid import Pid
from auvlab.control.pvs import Pvs, PvsConfig
from auvlab.control.s_surface import SSurface
from auvlab.errors import ConfigError

__all__ = ["CONTROLLERS", "make_controller", "controller_names"]


def _pvs_paper(config: Any = None, batch: int = 1, **gains: Any) -> Pvs:
    """PVS autopilot with the authors' retuned gains (:meth:`PvsConfig.paper`)."""
    return Pvs(config if config is not None else PvsConfig.paper(), batch=batch, **gains)


#: name -> factory ``f(config=None, batch=1, **gains)``; ``"ideal"`` is kinematic (no dynamics).
CONTROLLERS: dict[str, Callable[..., Any]] = {
    "s-surface": SSurface,
    "pid": Pid,
    "pvs": Pvs,
    "pvs-paper": _pvs_paper,
    "ideal": Ideal,
}


def controller_names() -> list[str]:
    """Registered controller names."""
    return list(CONTROLLERS)


def make_controller(name: str, config: Any = None, **kwargs: Any) -> Any:
    """Build a registered controller.

    Args:
        name: a key of :data:`CONTROLLERS`.
        config: the controller's config model instance (None: defaults).
        **kwargs: config fields to override (validated), and ``batch`` for law controllers.

    Raises:
        ConfigError: unknown name (the message lists the registered ones) or invalid gains.
    """
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise ConfigError("controller", f"unknown controller {name!r}; registered: "
                          f"{', '.join(CONTROLLERS)}") from None
    if factory is Ideal:
        kwargs.pop("batch", None)
    return factory(config, **kwargs)
