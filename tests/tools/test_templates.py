"""tools.templates: the prose of generated pages lives in docs/templates/ and is filled by name."""

from __future__ import annotations

import string

import pytest

from tools import templates


def test_a_missing_value_or_template_is_named() -> None:
    with pytest.raises(KeyError, match="'seconds'"):
        templates.render("offboard.md", flight_table="", delay_table="", fig_spiral="", fig_delay="")
    with pytest.raises(FileNotFoundError, match=r"no-such\.md"):
        templates.render("no-such.md")


def test_every_template_field_is_a_plain_name() -> None:
    """Fields are names the generator passes (no attribute or index lookups hidden in the prose)."""
    names = sorted(p.name for p in templates.TEMPLATES.glob("*.md"))
    assert {"commander.md", "estimation.md", "offboard.md", "survey.md", "reproduction.md"} <= set(names)
    for name in names:
        text = (templates.TEMPLATES / name).read_text(encoding="utf-8")
        fields = [f for _, f, _, _ in string.Formatter().parse(text) if f is not None]
        # a piece of fixed prose (a sentence the generator includes or leaves out) has no field
        assert fields or "{" not in text, name
        assert all(f.isidentifier() for f in fields), (name, [f for f in fields if not f.isidentifier()])


def test_filled_offboard_template_keeps_the_numbers() -> None:
    text = templates.render(
        "offboard.md",
        flight_table="| a |",
        delay_table="| b |",
        delay_summary="Late setpoints cost little.",
        seconds=46.4,
        fig_spiral="figures/s.png",
        fig_delay="figures/d.png",
    )
    assert (
        "(46 s)" in text
        and "| a |" in text
        and "Late setpoints cost little." in text
        and "![delay](figures/d.png)" in text
    )
