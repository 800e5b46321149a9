"""The experiment's object lists: every default object can be grasped from above."""

from __future__ import annotations

import pytest

from app.commands.experiment import footprint_too_wide
from app.experiment import DEFAULT_SEEN, DEFAULT_UNSEEN


@pytest.mark.parametrize("name", DEFAULT_SEEN + DEFAULT_UNSEEN)
def test_default_objects_fit_the_aperture(name):
    assert footprint_too_wide(name) is None


def test_a_can_wider_than_the_aperture_is_flagged():
    why = footprint_too_wide("002_master_chef_can")
    assert why is not None and "100 mm aperture" in why
