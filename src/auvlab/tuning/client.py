"""A small wrapper over the official ``openai`` client for any OpenAI-compatible endpoint.

What it adds: a model per module, JSON mode (dropped once if the server refuses it), base64 PNG
image parts for the vision module with a text-only fallback (config flag, or once the server
refuses images or fails a request that carries them), timeouts, its own retry loop with
exponential backoff on timeouts, connection errors, 429 and 5xx (the ``openai`` client's own
retries are off, so the count is exact), every request and response in the transcript, and
answers from a replay cache when one is given.

The API key is read only from the environment variable named in the config; it is passed to the
``openai`` client and to the transcript's redaction list, never logged or written.
"""

from __future__ import annotations

import base64
import hashlib
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from auvlab.errors import ConfigError
from auvlab.tuning.config import TuneConfig
from auvlab.tuning.errors import LLMTransportError, ReplayMissError
from auvlab.tuning.transcript import ReplayCache, Transcript, request_key

__all__ = ["ChatClient", "Completion", "image_part", "read_api_key", "NO_KEY"]

NO_KEY = "not-needed"
"""Placeholder key for local servers (llama.cpp, vLLM, Ollama) when the variable is unset."""


def read_api_key(config: TuneConfig) -> str:
    """The key from ``config.api_key_env``; a placeholder for a custom ``base_url`` if unset.

    Raises:
        ConfigError: the variable is unset and the endpoint is OpenAI's own.
    """
    key = os.environ.get(config.api_key_env, "")
    if key:
        return key
    if config.base_url:
        return NO_KEY
    raise ConfigError("api_key_env", f"environment variable {config.api_key_env} is not set "
                      "(set it, name another with --api-key-env, or give --base-url)")


def image_part(png: bytes | Path) -> dict[str, Any]:
    """An OpenAI ``image_url`` content part holding a base64 PNG."""
    data = png.read_bytes() if isinstance(png, Path) else png
    b64 = base64.b64encode(data).decode("ascii")
    return {"type": "image_url", "image_url": {"url": f"data:image/png;base64,{b64}"}}


@dataclass(frozen=True, slots=True)
class Completion:
    """One model answer.

    Attributes:
        content: the text returned.
        attempts: HTTP attempts made (0 when replayed).
        replayed: answered from the replay cache.
        used_images: images were sent with the request.
    """

    content: str
    attempts: int
    replayed: bool
    used_images: bool


class ChatClient:
    """Chat completions against one OpenAI-compatible endpoint.

    Args:
        config: the tuning config (models, sampling, timeouts, retries, JSON mode, vision).
        transcript: where every request, response and error is written.
        api_key: the key; by default :func:`read_api_key` (environment only).
        replay: recorded answers to use before (or, with ``config.replay_only``, instead of)
            the network.
        sleep: the backoff sleep (tests pass a fake).
        client: an ``openai.OpenAI``-like object (tests may inject one).
    """

    def __init__(
        self,
        config: TuneConfig,
        transcript: Transcript,
        *,
        api_key: str | None = None,
        replay: ReplayCache | None = None,
        sleep: Callable[[float], None] = time.sleep,
        client: Any = None,
    ) -> None:
        self.config = config
        self.transcript = transcript
        self.replay = replay
        self._sleep = sleep
        self._json_ok = config.json_mode
        self._vision_ok = config.vision
        self._key = api_key
        self._client = client
        if client is None and not (replay is not None and config.replay_only):
            self._key = api_key if api_key is not None else read_api_key(config)
            transcript.add_secret(self._key)
        elif api_key:
            transcript.add_secret(api_key)

    @property
    def vision_enabled(self) -> bool:
        """Whether images are still being sent (False after a refusal or by config)."""
        return self._vision_ok

    def _openai(self) -> Any:
        if self._client is None:
            import openai

            self._client = openai.OpenAI(
                api_key=self._key or NO_KEY, base_url=self.config.base_url,
                timeout=self.config.timeout_s, max_retries=0,
            )
        return self._client

    def chat(
        self,
        module: str,
        model: str,
        system: str,
        user: str,
        images: Sequence[tuple[str, bytes]] = (),
        iteration: int | None = None,
    ) -> Completion:
        """Ask one question.

        Args:
            module: module name for the transcript (``"log_analyzer"``, ...).
            model: model name.
            system: system prompt.
            user: user prompt text.
            images: ``(label, png_bytes)`` pairs; sent only while vision is enabled.
            iteration: iteration number, for the transcript.

        Returns:
            The completion.

        Raises:
            LLMTransportError: every attempt failed with a retryable or non-retryable error.
            ReplayMissError: replay-only mode and the request was not recorded.
        """
        key = request_key({
            "module": module, "model": model, "system": system, "user": user,
            "images": [[label, hashlib.sha256(png).hexdigest()] for label, png in images],
            "temperature": self.config.temperature, "top_p": self.config.top_p,
            "json_mode": self.config.json_mode, "vision": self.config.vision,
        })
        if self.replay is not None:
            hit = self.replay.pop(key)
            if hit is not None:
                self.transcript.write("response", module=module, iteration=iteration, key=key,
                                      content=hit, attempts=0, replayed=True)
                return Completion(hit, 0, True, False)
            if self.config.replay_only:
                self.transcript.write("error", module=module, iteration=iteration, key=key,
                                      error="replay miss")
                raise ReplayMissError(
                    f"{module}: request {key[:12]} is not in the replay transcript")
        use_images = bool(images) and self._vision_ok
        try:
            return self._send(module, model, system, user, images if use_images else (), key,
                              iteration)
        except LLMTransportError as exc:
            if not use_images:
                raise
            # The model cannot see: fall back to text only (the numbers are in the text anyway).
            # Servers say so differently: OpenAI and vLLM refuse with a 400 naming images;
            # llama.cpp's server answers 500 when a text-only chat template meets a list of
            # content parts. So any failure of an image request, after its retries, gets one
            # text-only attempt; if that fails too, its error is raised.
            self._vision_ok = False
            what = ("text-only: the endpoint refused image input" if _is_image_refusal(exc)
                    else "text-only: the request with images failed; retried without them")
            self.transcript.write("fallback", module=module, iteration=iteration, what=what,
                                  error=str(exc))
            return self._send(module, model, system, user, (), key, iteration)

    def _request(self, model: str, system: str, user: str,
                 images: Sequence[tuple[str, bytes]]) -> dict[str, Any]:
        if images:
            content: Any = [{"type": "text", "text": user}]
            for label, png in images:
                content.append({"type": "text", "text": f"Plot: {label}"})
                content.append(image_part(png))
        else:
            content = user
        req: dict[str, Any] = {
            "model": model,
            "messages": [{"role": "system", "content": system},
                         {"role": "user", "content": content}],
            "temperature": self.config.temperature,
            "top_p": self.config.top_p,
        }
        if self._json_ok:
            req["response_format"] = {"type": "json_object"}
        return req

    def _send(self, module: str, model: str, system: str, user: str,
              images: Sequence[tuple[str, bytes]], key: str, iteration: int | None) -> Completion:
        import openai

        req = self._request(model, system, user, images)
        self.transcript.write("request", module=module, iteration=iteration, key=key, request=req)
        attempts, delay = 0, self.config.backoff_s
        while True:
            attempts += 1
            try:
                resp = self._openai().chat.completions.create(**req, timeout=self.config.timeout_s)
                content = resp.choices[0].message.content or ""
            except openai.BadRequestError as exc:
                if "response_format" in req and _mentions(exc, "response_format", "json"):
                    # The server does not do JSON mode: ask again without it (prompts demand JSON).
                    self._json_ok = False
                    req = {k: v for k, v in req.items() if k != "response_format"}
                    self.transcript.write("fallback", module=module, iteration=iteration,
                                          what="no response_format: refused by the endpoint",
                                          error=_short(exc))
                    continue
                self.transcript.write("error", module=module, iteration=iteration, key=key,
                                      attempt=attempts, error=_short(exc), retry=False)
                raise LLMTransportError(f"{module}: request refused: {_short(exc)}",
                                        attempts) from None
            except (openai.APITimeoutError, openai.APIConnectionError, openai.RateLimitError,
                    openai.InternalServerError) as exc:
                last = _short(exc)
                retry = attempts <= self.config.max_retries
                self.transcript.write("error", module=module, iteration=iteration, key=key,
                                      attempt=attempts, error=last, retry=retry)
                if not retry:
                    raise LLMTransportError(
                        f"{module}: endpoint failed after {attempts} attempts: {last}", attempts
                    ) from None
                self._sleep(delay)
                delay *= 2
                continue
            except openai.APIStatusError as exc:
                self.transcript.write("error", module=module, iteration=iteration, key=key,
                                      attempt=attempts, error=_short(exc), retry=False)
                raise LLMTransportError(f"{module}: {_short(exc)}", attempts) from None
            self.transcript.write("response", module=module, iteration=iteration, key=key,
                                  content=content, attempts=attempts, replayed=False)
            return Completion(content, attempts, False, bool(images))


def _short(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {str(exc)[:300]}"


def _mentions(exc: BaseException, *words: str) -> bool:
    text = str(exc).lower()
    return any(w in text for w in words)


def _is_image_refusal(exc: LLMTransportError) -> bool:
    return "refused" in str(exc) and _mentions(exc, "image", "vision", "multimodal", "image_url")
