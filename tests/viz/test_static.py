"""Static views: PNGs open, are not blank, are byte-identical on a rerun; rgb_array's shape."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from viz_helpers import assert_not_blank, dc_record, tt_record

from auvlab.errors import ConfigError
from auvlab.viz import static


def _png_rgb(path: Path) -> np.ndarray:
    with Image.open(path) as im:
        assert im.format == "PNG"
        return np.asarray(im.convert("RGB"))


def test_figure6_two_panels_deterministic(tmp_path: Path) -> None:
    a = static.figure6(dc_record(), tt_record(), tmp_path / "a.png", dpi=60)
    b = static.figure6(dc_record(), tt_record(), tmp_path / "b.png", dpi=60)
    rgb = _png_rgb(a)
    assert rgb.shape[1] > 1.9 * rgb.shape[0]  # two panels side by side
    assert_not_blank(rgb)
    assert a.read_bytes() == b.read_bytes()


def test_single_record_png(tmp_path: Path) -> None:
    p = static.save_png(tt_record(), tmp_path / "tt.png", dpi=50, show_waves=True)
    assert_not_blank(_png_rgb(p))


def test_overview_has_three_panels() -> None:
    fig = static.figure_overview(dc_record(), dpi=40)
    assert len([ax for ax in fig.axes if ax.get_label() != "<colorbar>"]) == 3
    assert_not_blank(static.figure_rgb(fig))


@pytest.mark.parametrize("view", ["3d", "top"])
def test_rgb_array(view: static.View) -> None:
    img = static.rgb_array(tt_record(), 60, view=view, width=200, height=150)
    assert img.shape == (150, 200, 3) and img.dtype == np.uint8
    assert_not_blank(img)


def test_upto_draws_less_and_checks_range() -> None:
    early = static.rgb_array(dc_record(), 0, view="top", width=160, height=120)
    late = static.rgb_array(dc_record(), -1, view="top", width=160, height=120)
    assert not np.array_equal(early, late)
    with pytest.raises(ConfigError, match="upto"):
        static.rgb_array(dc_record(), 10_000, width=160, height=120)
    with pytest.raises(ConfigError, match="view"):
        static.rgb_array(dc_record(), view="side", width=160, height=120)  # type: ignore[arg-type]


def test_titles_must_match_panels() -> None:
    with pytest.raises(ConfigError, match="titles"):
        static.figure_3d([dc_record(), tt_record()], titles=["only one"])
