"""Prompt templates: package files ``tuning/prompts/<name>.md`` rendered with string.Template."""

from __future__ import annotations

from collections.abc import Mapping
from functools import cache
from importlib import resources
from string import Template

from auvlab.tuning.errors import TuningError

__all__ = ["load_template", "render", "MODULES"]

MODULES = ("log_analyzer", "parameter_tracking", "selector", "parser")
"""The four modules of paper Fig. 2, in the order they run."""


@cache
def load_template(name: str) -> Template:
    """The template ``prompts/<name>.md``.

    Raises:
        TuningError: no such template.
    """
    try:
        text = resources.files("auvlab.tuning").joinpath(f"prompts/{name}.md").read_text("utf-8")
    except FileNotFoundError:
        raise TuningError(f"prompt template {name!r} not found in auvlab/tuning/prompts") from None
    return Template(text)


def render(name: str, values: Mapping[str, str]) -> str:
    """Render template ``name``; every ``$placeholder`` must have a value.

    Raises:
        TuningError: a placeholder has no value.
    """
    try:
        return load_template(name).substitute(values)
    except KeyError as exc:
        raise TuningError(f"prompt template {name!r}: no value for ${exc.args[0]}") from None
