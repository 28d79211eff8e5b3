"""Low-level controllers (paper Sec. III-B): S-surface, PID, PVS autopilot and Ideal mode.

All share :class:`~auvlab.control.base.Controller` and are built by name from
:data:`~auvlab.control.registry.CONTROLLERS`; :mod:`auvlab.control.closed_loop` runs a law, the
sea and the vehicle in one compiled call; :mod:`auvlab.control.metrics` scores tracking.
"""

from auvlab.control.base import Controller, ControllerState, pack_reference
from auvlab.control.registry import CONTROLLERS, make_controller

__all__ = ["Controller", "ControllerState", "pack_reference", "CONTROLLERS", "make_controller"]
