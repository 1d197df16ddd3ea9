"""The generators whose prose lives in docs/templates/: rendered from the results they saved
(docs/*.json), each gives back the committed page or section byte for byte, so a template that
loses a sentence, a field or a blank line fails here."""

from __future__ import annotations

import json
import math
import string
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from flightcore.sweep import ROW_COLUMNS, SweepConfig, parse_vary
from tools import templates
from tools.reports import (
    controller_report,
    count_evaluate,
    hil_study,
    reproduce,
    robustness,
    yield_validation,
)

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"


def _between(text: str, begin: str, end: str) -> str:
    assert begin in text and end in text, (begin, end)
    return text.split(begin, 1)[1].split(end, 1)[0]


def _json(name: str) -> Any:
    return json.loads((DOCS / name).read_text(encoding="utf-8"))


def test_count_evaluation_section_is_the_committed_one(tmp_path: Path) -> None:
    doc = tmp_path / "yield.md"
    doc.write_text((DOCS / "yield.md").read_text(encoding="utf-8"), encoding="utf-8")
    md = count_evaluate.to_markdown(_json("yield_eval.json"))
    assert "{" not in md.replace("{}", "")  # no field left unfilled ({} is an empty counter dict)
    count_evaluate.write_docs(doc, md)
    assert doc.read_text(encoding="utf-8") == (DOCS / "yield.md").read_text(encoding="utf-8")


def test_yield_validation_section_is_the_committed_one(tmp_path: Path) -> None:
    run = yield_validation.load_run(DOCS / "yield_validation.json")
    more = yield_validation.merge_runs(
        [run, yield_validation.load_run(DOCS / "yield_validation_supplementary.json")]
    )
    md = yield_validation.to_markdown(run, supplementary=more)
    committed = _between(
        (DOCS / "yield.md").read_text(encoding="utf-8"), yield_validation.BEGIN, yield_validation.END
    )
    assert committed == f"\n<!-- written by `python -m tools.reports.yield_validation` -->\n\n{md}\n"
    # without the supplementary runs the paragraph about them goes, the rest stays
    alone = yield_validation.to_markdown(run)
    assert "`--supplementary`" in md and "`--supplementary`" not in alone
    assert alone.endswith("yield_interval_coverage.png)\n") and "Jensen" in alone


def test_hil_results_page_is_the_committed_one() -> None:
    md = hil_study.to_markdown(_json("hil_results.json"), "hil_spiral.png")
    assert md == (DOCS / "hil_results.md").read_text(encoding="utf-8")


def test_controller_report_page_is_the_committed_one(tmp_path: Path) -> None:
    data = _json("reproduction_ekf.json")
    assert controller_report.ekf_page(data) == (DOCS / "reproduction_ekf.md").read_text(encoding="utf-8")
    # the section spliced into a report replaces its markers' contents only
    doc = tmp_path / "r.md"
    doc.write_text(f"# R\n\n{controller_report.EKF_BEGIN}\nold\n{controller_report.EKF_END}\n\n## Tail\n")
    controller_report._update_report(doc, data)
    text = doc.read_text()
    assert (
        "old" not in text
        and text.startswith("# R\n\n")
        and text.endswith(f"{controller_report.EKF_END}\n\n## Tail\n")
    )
    assert _between(
        text, controller_report.EKF_BEGIN, controller_report.EKF_END
    ) == "\n" + reproduce.ekf_markdown(data)


def _saved_flights() -> tuple[list[reproduce.Flight], list[dict[str, Any]]]:
    saved = _json("reproduction.json")
    empty = np.zeros((0, 6))
    flights = [
        reproduce.Flight(
            f["controller"], f["plant"], f["scenario"], f["summary"], *(empty,) * 6, f["disturbance"]
        )
        for f in saved["flights"]
    ]
    return flights, saved["held_out"]


def _unmarked(part: str) -> str:
    """A report part without the EKF section's trailing markers (the template writes them; a
    report generated before the template had none)."""
    return part.removesuffix(
        "<!-- EKF section: python -m tools.reports.controller_report -->\n"
    ).removesuffix("<!-- end of EKF section -->\n")


def test_reproduction_report_from_the_saved_flights(tmp_path: Path) -> None:
    """Everything the report takes from docs/reproduction.json is the committed text; the wall
    time, the EKF section's markers and the yaw-reserve rows (not saved) aside."""
    flights, held_out = _saved_flights()
    ekf = _json("reproduction_ekf.json")
    yaw = [
        {
            "plant": "thesis",
            "controller": "stsmc",
            "yaw_reserve_frac": 0.3,
            "nominal": {"x": 1.0, "y": 1.0, "z": 1.0, "psi": 0.25},
            "heavy": {"x": 2.0, "y": 3.0, "z": 4.0, "psi": 0.5},
        }
    ]
    path = reproduce.write_report(
        flights, ("thesis", "full"), tmp_path, DOCS / "figures", 1234.4, False, held_out, ekf, yaw
    )
    text = path.read_text(encoding="utf-8")
    committed = (DOCS / "reproduction.md").read_text(encoding="utf-8")
    assert f"{len(flights)} flights, 1234 s wall time." in text
    for begin, end in (
        ("## Issue 13:", "## On the EKF estimate"),
        ("## On the EKF estimate", "### Yaw reserve"),
        ("## Where we differ from the thesis", "\n<!-- robustness:start -->"),
    ):
        part = _between(text + "\n<!-- robustness:start -->", begin, end)
        assert _unmarked(part) == _unmarked(_between(committed, begin, end)), begin
    assert "| thesis  | stsmc        |                0.3 | 2 (2x)" in text and "heavy psi" in text


def test_reproduction_report_without_the_optional_parts(tmp_path: Path) -> None:
    flights, _ = _saved_flights()
    text = reproduce.write_report(flights[:4], ("thesis",), tmp_path, tmp_path, 7.0, True).read_text()
    assert "4 flights, 7 s wall time — QUICK RUN (flights cut to 12 s): not a result.\n" in text
    assert "Not flown in this run" in text and "## Held-out set" not in text and "### Yaw reserve" not in text
    assert "## full plant" not in text and "The full plant adds" not in text
    assert text.endswith("\n") and not text.endswith("\n\n")


def _sweep_rows(config: SweepConfig) -> list[dict[str, Any]]:
    rows = []
    for case in config.cases():
        r: dict[str, Any] = dict.fromkeys(ROW_COLUMNS, 0.0)
        crashed = case.run_id == 0 and case.controller == "pid"
        r.update(controller=case.controller, crashed=crashed, failsafe=False)
        r.update(
            {
                c: math.nan if crashed else 0.1 * (case.run_id + 1)
                for c in ROW_COLUMNS
                if c.startswith("itae_")
            }
        )
        rows.append(r)
    return rows


@pytest.mark.parametrize("runs, full_runs", [(3, 200), (3, 3)])
def test_robustness_section_fills_its_template(runs: int, full_runs: int) -> None:
    config = SweepConfig("spiral-cylinder", ("stsmc", "pid"), runs, parse_vary("mass=0.5:1.2"), 5)
    calls = [{"engine": "ray", "flown": 6, "wall_s": 9.6}]
    text = robustness.section(config, _sweep_rows(config), "figs", calls, full_runs)
    assert text.startswith(robustness.START + "\n## Robustness: Monte-Carlo sweep\n\n")
    assert text.endswith(
        "![Failure map over mass and wind](figs/robustness_failures.png)\n\n" + robustness.END
    )
    assert "3 runs x 2 controllers = 6 flights of the spiral-cylinder scenario (30 s, thesis plant" in text
    assert "seed 5; each run draws uniformly: mass_kg 0.5-1.2 (" in text
    assert (
        "Flown in 6 flights, 10 s wall on the ray engine.\n" in text
        and "Crashed flights: stsmc 0, pid 1.\n" in text
    )
    assert ("**Smaller than the target:** 3 runs per controller instead of 200" in text) == (runs < full_runs)
    assert "\n\n\n" not in text
    assert "(no timing recorded)" in robustness.section(config, _sweep_rows(config), "f", [], full_runs)


def test_every_template_is_used_by_a_generator() -> None:
    """No template is left behind when a generator drops it: each name appears in tools/."""
    sources = "".join(p.read_text(encoding="utf-8") for p in (ROOT / "tools").rglob("*.py"))
    for path in templates.TEMPLATES.glob("*.md"):
        assert f'"{path.name}"' in sources, path.name
        fields = [f for _, f, _, _ in string.Formatter().parse(path.read_text(encoding="utf-8")) if f]
        assert all(f.isidentifier() for f in fields), path.name


def test_gopro_bench_page_renders_from_its_saved_results() -> None:
    """docs/capture_gopro_bench.md is `benchmarks.gopro`'s page for docs/capture_gopro_bench.json."""
    from tools.docs import gopro_bench_doc

    saved = json.loads((ROOT / "docs" / "capture_gopro_bench.json").read_text(encoding="utf-8"))
    page = (ROOT / "docs" / "capture_gopro_bench.md").read_text(encoding="utf-8")
    assert gopro_bench_doc.to_markdown(saved, saved["command"]) == page
