"""Fixtures for the survey-planner tests."""

from __future__ import annotations

import pytest


@pytest.fixture
def thesis_plan():
    from survey.field import parse_field
    from survey.plan import make_plan, thesis_preset_options

    return make_plan(parse_field("1ha"), thesis_preset_options())
