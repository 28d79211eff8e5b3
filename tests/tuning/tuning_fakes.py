"""Test doubles for the tuning loop: a small simulated yaw plant and a fake OpenAI server.

The plant is a real (tiny) simulation: heading ψ with a first-order yaw-rate (Nomoto) response,
T ṙ + r = K u, driven by the S-surface u = tanh((ζ1 e + ζ2 ė)/2) = 2/(1+exp(-ζ1 e - ζ2 ė)) - 1
(paper Eq. (8)), K = 0.26 rad/s (REMUS yaw-rate limit), T = 3 s, 20 Hz, heading steps.
"""

from __future__ import annotations

import json
import threading
from collections.abc import Callable
from functools import lru_cache
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

import numpy as np

from auvlab.control.metrics import channel_features, nrmse
from auvlab.errors import AuvlabError
from auvlab.tuning.config import TuneConfig
from auvlab.tuning.loop import TuningProblem
from auvlab.tuning.preferences import ChannelSpec, Preferences, Requirement
from auvlab.tuning.protocols import (
    ChannelTracking,
    Evaluation,
    IterationState,
    TrackingResult,
    TrainResult,
)
from auvlab.tuning.schemas import ParamSpace, ParamSpec

__all__ = ["simulate_yaw", "yaw_features", "FakeTrain", "FakeTrack", "fake_evaluate", "problem",
           "Crash", "FakeLLM", "good_replies"]

LEVELS = (0.0, 1.0, -0.5, 0.8, 0.0, 1.2)  # heading reference steps [rad]


@lru_cache(maxsize=256)
def simulate_yaw(z1: float, z2: float, K: float = 0.26, T: float = 3.0, dt: float = 0.05,
                 tend: float = 120.0) -> tuple[np.ndarray, ...]:
    """(t, ref, psi, u): the heading loop under S-surface control, forward Euler."""
    n = int(tend / dt)
    t = np.arange(n) * dt
    ref = np.zeros(n)
    seg = n // len(LEVELS)
    for i, level in enumerate(LEVELS):
        ref[i * seg:] = level
    psi = r = 0.0
    y, u = np.zeros(n), np.zeros(n)
    for k in range(n):
        e, ed = ref[k] - psi, -r
        u[k] = np.tanh((z1 * e + z2 * ed) / 2.0)
        r += dt * (K * u[k] - r) / T
        psi += dt * r
        y[k] = psi
    return t, ref, y, u


def _quality(params: dict[str, float], ideal: bool) -> float:
    if ideal:
        return 1.0
    t, ref, y, u = simulate_yaw(params["yaw.zeta1"], params["yaw.zeta2"])
    return float(np.clip(1.2 - nrmse(ref, y), 0.0, 1.0))


def yaw_features(t: np.ndarray, ref: np.ndarray, y: np.ndarray,
                 u: np.ndarray | None = None) -> dict[str, float]:
    """The plant's features in the tracking experiment's yaw units and settings (deg)."""
    return channel_features(t, np.degrees(ref), np.degrees(y), u, None if u is None else 1.0,
                            angle=True, band=1.0, min_step=10.0, settle_abs=2.0)


class Crash(AuvlabError):
    """Raised by the fake train to simulate a kill during an iteration."""


class FakeTrain:
    """SSN rises with tracking quality and the waypoint weight; danger time falls with safety."""

    def __init__(self, crash_at: int | None = None) -> None:
        self.crash_at = crash_at
        self.calls: list[int] = []

    def targets(self, params: dict[str, float], ideal: bool) -> tuple[float, float]:
        w = params["reward.waypoint"]
        ssn = 30.0 * _quality(params, ideal) * w / (w + 1.0)
        danger = 200.0 / (1.0 + params["reward.safety"])
        return ssn, danger

    def __call__(self, params: dict[str, float], budget: int, workdir: Path,
                 state: IterationState) -> TrainResult:
        self.calls.append(state.iteration)
        if self.crash_at is not None and state.iteration == self.crash_at:
            (workdir / "partial.ckpt").write_text("half-written")
            raise Crash(f"killed during iteration {state.iteration}")
        ssn, danger = self.targets(params, state.ideal)
        rng = np.random.default_rng(1000 + state.iteration)
        x = 1.0 - np.exp(-np.linspace(0.0, 5.0, 40))
        ckpt = workdir / "policy.ckpt"
        ckpt.write_text(json.dumps(params))
        return TrainResult(
            series={"ssn": list(ssn * x + 0.2 * rng.standard_normal(40)),
                    "danger_time": list(800.0 - (800.0 - danger) * x + rng.standard_normal(40))},
            higher_is_better={"ssn": True, "danger_time": False},
            checkpoint=str(ckpt), info={"steps": budget},
        )


def fake_evaluate(params: dict[str, float], train: TrainResult, workdir: Path,
                  state: IterationState) -> Evaluation:
    """Exact targets as metrics, and a toy 2-D path whose wiggle falls with ζ1."""
    ssn, danger = FakeTrain().targets(params, state.ideal)
    s = np.linspace(0, 6 * np.pi, 200)
    a = 20.0 / (1.0 + params.get("yaw.zeta1", 1.0))
    return Evaluation(metrics={"ssn": ssn, "danger_time": danger},
                      trajectories={"auv0": [list(100 + 60 * np.cos(s / 3)),
                                             list(100 + 60 * np.sin(s / 3) + a * np.sin(s))]})


class FakeTrack:
    """Tracking features from :func:`simulate_yaw`; a PNG plot per iteration if ``plots``."""

    def __init__(self, plots: bool = False) -> None:
        self.plots = plots

    def __call__(self, params: dict[str, float], workdir: Path,
                 state: IterationState) -> TrackingResult:
        z1, z2 = params["yaw.zeta1"], params["yaw.zeta2"]
        t, ref, y, u = simulate_yaw(z1, z2)
        plot = None
        if self.plots:
            import matplotlib

            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(figsize=(3, 2))
            ax.plot(t, ref, "k--", t, y, "b-")
            ax.set_title(f"yaw ζ1={z1:g}, ζ2={z2:g}", fontsize=7)
            plot = workdir / "yaw.png"
            fig.savefig(plot, dpi=50, metadata={"Software": None})
            plt.close(fig)
        return TrackingResult({"yaw": ChannelTracking(yaw_features(t, ref, y, u), plot)})


def problem(rise_time: float = 9.0, **spec: float | None) -> TuningProblem:
    """Two reward weights and one S-surface channel (yaw), starting under-regulated.

    The yaw spec is in :func:`~auvlab.control.metrics.channel_features` units; ``spec``
    overrides its other limits (None: no limit). Oscillation: the plant's reference changes
    every 20 s, so a damped response crosses about 3 times a minute (measured 2-2.5 /min for
    ζ1 <= 2) and a ringing one 7-12 /min (ζ1 >= 4): 4 /min separates them.
    """
    space = ParamSpace(specs=(
        ParamSpec(name="reward.waypoint", kind="reward_weight", default=1.0, lower=0.01,
                  upper=100.0, description="waypoint tracking and service bonus"),
        ParamSpec(name="reward.safety", kind="reward_weight", default=1.0, lower=0.01,
                  upper=100.0, description="seabed band penalty"),
        ParamSpec(name="yaw.zeta1", kind="controller_gain", default=0.1, lower=0.01, upper=20.0,
                  channel="yaw", role="zeta1"),
        ParamSpec(name="yaw.zeta2", kind="controller_gain", default=1.0, lower=0.1, upper=20.0,
                  channel="yaw", role="zeta2"),
    ))
    prefs = Preferences(
        task="toy-collection", description="serve nodes safely",
        preferences=["SSN first"],
        requirements=[
            Requirement(metric="ssn", goal="higher", target=7.0, weight=2.0,
                        term="reward.waypoint"),
            Requirement(metric="danger_time", goal="lower", target=50.0, term="reward.safety"),
        ],
        tracking={"yaw": ChannelSpec(**{"rise_time": rise_time, "overshoot": 10.0,
                                        "settling_time": 15.0, "oscillation_index": 4.0,
                                        **spec})},
    )
    facts = {"sea": {"preset": "ES", "max_water_speed_m_s": 2.0}, "vehicle": "REMUS 100"}
    return TuningProblem(space=space, preferences=prefs, env_facts=facts)


def config(**kw: Any) -> TuneConfig:
    """A fast config (tiny backoff, short timeouts)."""
    base = dict(ideal_iterations=0, iterations=3, train_steps=10, patience=3, backoff_s=0.0,
                timeout_s=5.0, max_retries=2, max_reasks=2, api_key_env="AUVLAB_TEST_KEY")
    base.update(kw)
    return TuneConfig(**base)


# --------------------------------------------------------------------------------------------
# A local OpenAI-compatible server
# --------------------------------------------------------------------------------------------
Reply = tuple[int, Any, float]  # (HTTP status, content str or error dict, delay seconds)


def good_replies(module: str, body: dict[str, Any], n: int) -> Reply:
    """Valid replies for the analysis modules; the parser keeps the parameters and stops."""
    content = {
        "log_analyzer": {"summary": "SSN improves but lags", "lagging": ["ssn"]},
        "parameter_tracking": {"summary": "yaw sluggish", "channels": {"yaw": "sluggish"},
                               "controller_is_bottleneck": True,
                               "controller_limit_reached": False},
        "selector": {"bottleneck": "controller", "terminate": False,
                     "decision": "yaw.zeta1 x10", "reason": "slow"},
        "parser": {"changes": [], "bottleneck": "none", "terminate": True, "reason": "done"},
    }[module]
    return 200, json.dumps(content), 0.0


class FakeLLM:
    """``/v1/chat/completions`` on 127.0.0.1 (random port), answered by ``script``.

    ``script(module, body, n)`` gets the module named in the system prompt, the request body and
    how many requests that module has had (0-based), and returns ``(status, content, delay)``.
    """

    def __init__(self, script: Callable[[str, dict[str, Any], int], Reply]) -> None:
        self.script = script
        self.requests: list[dict[str, Any]] = []
        self.headers: list[dict[str, str]] = []
        self.counts: dict[str, int] = {}
        outer = self

        class Handler(BaseHTTPRequestHandler):
            def log_message(self, *args: Any) -> None:  # keep test output clean
                return

            def do_POST(self) -> None:  # noqa: N802 (http.server's name)
                body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
                system = body["messages"][0]["content"]
                module = system.split("MODULE: ", 1)[1].split()[0]
                n = outer.counts.get(module, 0)
                outer.counts[module] = n + 1
                outer.requests.append({"module": module, "body": body})
                outer.headers.append(dict(self.headers))
                status, content, delay = outer.script(module, body, n)
                if delay:
                    threading.Event().wait(delay)
                if status == 200:
                    payload = {"id": "x", "object": "chat.completion", "created": 0,
                               "model": body["model"],
                               "choices": [{"index": 0, "finish_reason": "stop",
                                            "message": {"role": "assistant", "content": content}}],
                               "usage": {"prompt_tokens": 1, "completion_tokens": 1,
                                         "total_tokens": 2}}
                else:
                    payload = {"error": {"message": content, "type": "server_error"}}
                data = json.dumps(payload).encode()
                try:
                    self.send_response(status)
                    self.send_header("Content-Type", "application/json")
                    self.send_header("Content-Length", str(len(data)))
                    self.end_headers()
                    self.wfile.write(data)
                except (BrokenPipeError, ConnectionResetError):  # client timed out and left
                    pass

        self.server = ThreadingHTTPServer(("127.0.0.1", 0), Handler)
        self.server.daemon_threads = True
        self.thread = threading.Thread(target=self.server.serve_forever, daemon=True)

    @property
    def base_url(self) -> str:
        return f"http://127.0.0.1:{self.server.server_address[1]}/v1"

    def __enter__(self) -> FakeLLM:
        self.thread.start()
        return self

    def __exit__(self, *exc: Any) -> None:
        self.server.shutdown()
        self.server.server_close()

    def of(self, module: str) -> list[dict[str, Any]]:
        """Request bodies a module sent, in order."""
        return [r["body"] for r in self.requests if r["module"] == module]
