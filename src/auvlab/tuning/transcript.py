"""JSONL transcript of every prompt and response, with key redaction and an exact replay cache.

Each line is one event (``{"event": "request"|"response"|"error"|"advice", ...}``). Anything that
looks like an API key (``sk-…``, ``Bearer …``, ``api_key=…``) and the actual key value, when
known, are replaced by ``[REDACTED]`` before a line is written. Images are stored as their
SHA-256 and size, not their bytes; the replay key (:func:`request_key`) hashes the full request,
images included, so a replay answers only requests identical to the recorded ones.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
from collections import defaultdict, deque
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

__all__ = ["Transcript", "ReplayCache", "redact", "request_key", "read_jsonl", "REDACTED"]

REDACTED = "[REDACTED]"
_KEY_PATTERNS = (
    re.compile(r"sk-[A-Za-z0-9_\-]{8,}"),
    re.compile(r"(?i)bearer\s+[A-Za-z0-9_\-\.=]{8,}"),
    re.compile(r"(?i)(api[_-]?key[\"']?\s*[:=]\s*[\"']?)[A-Za-z0-9_\-\.]{8,}"),
)
_DATA_URL = re.compile(r"^data:(image/[a-z]+);base64,(.*)$", re.S)


def redact(obj: Any, secrets: Iterable[str] = ()) -> Any:
    """A copy of ``obj`` with key-like strings and the given secrets replaced by ``[REDACTED]``.

    Args:
        obj: any JSON-like value (dicts, lists, strings, numbers).
        secrets: exact values to remove (e.g. the API key read from the environment).
    """
    secrets = [s for s in secrets if s and len(s) >= 4]
    if isinstance(obj, str):
        m = _DATA_URL.match(obj)
        if m:  # an image: keep a fingerprint, not the bytes
            data = m.group(2).encode()
            digest = hashlib.sha256(data).hexdigest()[:16]
            return f"<{m.group(1)} sha256={digest} b64len={len(data)}>"
        for s in secrets:
            obj = obj.replace(s, REDACTED)
        for pat in _KEY_PATTERNS:
            obj = pat.sub(lambda mm: (mm.group(1) if mm.lastindex else "") + REDACTED, obj)
        return obj
    if isinstance(obj, Mapping):
        return {str(k): redact(v, secrets) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [redact(v, secrets) for v in obj]
    return obj


def request_key(request: Mapping[str, Any]) -> str:
    """SHA-256 of a request's canonical JSON (model, messages, sampling settings, format)."""
    blob = json.dumps(request, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(blob.encode()).hexdigest()


def read_jsonl(path: str | Path) -> list[dict[str, Any]]:
    """Records of a JSONL file; a truncated last line (a kill mid-write) is ignored."""
    p = Path(path)
    if not p.exists():
        return []
    out = []
    lines = p.read_text(encoding="utf-8").splitlines()
    for i, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            if i == len(lines) - 1:
                break
            raise
    return out


class Transcript:
    """Append-only JSONL transcript; every line is redacted, flushed and fsynced.

    Args:
        path: the ``transcript.jsonl`` file (created with its folder).
        secrets: exact values that must never be written (the API key).
    """

    def __init__(self, path: str | Path, secrets: Iterable[str] = ()) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._secrets = [s for s in secrets if s]

    def add_secret(self, secret: str | None) -> None:
        """Also redact ``secret`` from now on."""
        if secret:
            self._secrets.append(secret)

    def redact(self, obj: Any) -> Any:
        """``obj`` with key-like strings and this transcript's secrets redacted."""
        return redact(obj, self._secrets)

    def write(self, event: str, **fields: Any) -> None:
        """Append one event."""
        rec = self.redact({"event": event, **fields})
        line = json.dumps(rec, ensure_ascii=False, default=str)
        with self.path.open("a", encoding="utf-8") as f:
            f.write(line + "\n")
            f.flush()
            os.fsync(f.fileno())


class ReplayCache:
    """Recorded responses by request key, answered in recorded order for repeated keys.

    Build it from a transcript with :meth:`from_transcript`; :meth:`pop` returns the next
    recorded completion text for a request key, or None.
    """

    def __init__(self, entries: Iterable[tuple[str, str]] = ()) -> None:
        self._q: dict[str, deque[str]] = defaultdict(deque)
        for k, v in entries:
            self._q[k].append(v)

    @classmethod
    def from_transcript(cls, path: str | Path) -> ReplayCache:
        """Every successful ``response`` event of a transcript."""
        return cls((r["key"], r["content"]) for r in read_jsonl(path)
                   if r.get("event") == "response" and "key" in r and "content" in r)

    def pop(self, key: str) -> str | None:
        """The next recorded completion for ``key`` (None if there is none left)."""
        q = self._q.get(key)
        return q.popleft() if q else None

    def __len__(self) -> int:
        return sum(len(q) for q in self._q.values())
