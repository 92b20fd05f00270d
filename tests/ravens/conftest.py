"""Small Ravens workbenches for fast tests."""

from __future__ import annotations

import pytest

from romannet.ravens.config import RavensConfig


@pytest.fixture
def small_ravens() -> RavensConfig:
    """Three 320 x 240 views and a 160 x 80 map at 6.25 mm (the CPU preset's sizes)."""
    return RavensConfig(camera_width=320, camera_height=240, camera_fx=225.0, camera_fy=225.0, resolution=0.00625)
