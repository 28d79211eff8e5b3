"""Configuration of a tuning run (``auvlab tune``), one pydantic model with literal defaults."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from auvlab.config import StrictModel

__all__ = ["TuneConfig", "AdvisorName"]

AdvisorName = Literal["heuristic", "openai", "optuna"]


class TuneConfig(StrictModel):
    """Settings of the LLM-enhanced joint optimisation loop (paper Sec. III-C, Table I).

    Args:
        advisor: ``"openai"`` (any OpenAI-compatible endpoint), ``"heuristic"`` (a deterministic
            rule-based expert, not an LLM) or ``"optuna"`` (TPE over the same space and budget).
        model: text model for the Log Analyzer, Selector and Parser (paper: DeepSeek-V3).
        vision_model: vision model for Parameter Tracking (paper: GPT-4o).
        base_url: OpenAI-compatible endpoint (``http://127.0.0.1:8000/v1``); None = OpenAI.
        api_key_env: name of the environment variable holding the key; the key itself is
            never a config value and never written anywhere.
        iterations: maximum controller-constrained iterations.
        ideal_iterations: maximum preliminary reward-only iterations in the Ideal setting
            (no control characteristics, paper Sec. III-C); 0 skips the stage.
        train_steps: training budget per iteration (environment steps).
        patience: stop a stage after this many iterations without improving the utility Υ.
        min_improvement: smallest rise of Υ (absolute) that counts as an improvement.
        temperature: sampling temperature (paper: 0.5).
        top_p: nucleus sampling (paper: 1).
        timeout_s: per-request timeout.
        max_retries: HTTP retries on timeouts, connection errors, 429 and 5xx.
        backoff_s: first backoff; doubles per retry.
        max_reasks: re-asks with the validation error after an unparsable or invalid reply.
        json_mode: ask for ``response_format={"type": "json_object"}`` (dropped if refused).
        vision: send tracking plots as images; False = text-only (numbers always go).
        memory_size: the Parameter Tracking memory keeps this many latest records plus the best.
        max_advisor_failures: stop after this many consecutive iterations whose advice failed.
        replay: path of a recorded ``transcript.jsonl`` to answer requests from.
        replay_only: with ``replay``, a request that is not recorded is an error (no network).
        seed: seed of the run (training, Optuna's sampler).
    """

    advisor: AdvisorName = "heuristic"
    model: str = "deepseek-chat"
    vision_model: str = "gpt-4o"
    base_url: str | None = None
    api_key_env: str = Field(default="OPENAI_API_KEY", pattern=r"^[A-Za-z_][A-Za-z0-9_]*$")
    iterations: int = Field(default=5, ge=1, le=100)
    ideal_iterations: int = Field(default=1, ge=0, le=100)
    train_steps: int = Field(default=20_000, ge=1)
    patience: int = Field(default=2, ge=1)
    min_improvement: float = Field(default=1e-3, ge=0.0)
    temperature: float = Field(default=0.5, ge=0.0, le=2.0)
    top_p: float = Field(default=1.0, gt=0.0, le=1.0)
    timeout_s: float = Field(default=120.0, gt=0.0)
    max_retries: int = Field(default=3, ge=0, le=10)
    backoff_s: float = Field(default=1.0, ge=0.0)
    max_reasks: int = Field(default=2, ge=0, le=10)
    json_mode: bool = True
    vision: bool = True
    memory_size: int = Field(default=3, ge=1, le=50)
    max_advisor_failures: int = Field(default=2, ge=1)
    replay: str | None = None
    replay_only: bool = False
    seed: int = 0
