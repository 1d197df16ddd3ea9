"""The prose of generated documents lives in docs/templates/*.md, not in Python strings: a template
is Markdown with `str.format` fields (`{name}`, `{seconds:.0f}`) that the generator fills with
numbers it measured; literal braces are doubled (`{{`, `}}`)."""

from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TEMPLATES = ROOT / "docs" / "templates"


def render(name: str, **values: object) -> str:
    """Fill docs/templates/`name` with `values`; a field the template names but `values` lacks is
    an error naming the field and the template."""
    path = TEMPLATES / name
    if not path.is_file():
        raise FileNotFoundError(f"no template {path}")
    try:
        return path.read_text(encoding="utf-8").format(**values)
    except KeyError as exc:
        raise KeyError(f"template {name} needs a value for {exc.args[0]!r}") from None
