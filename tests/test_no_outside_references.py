"""Nothing in the repository points at documents a person who clones it does not have: the
reading notes and reference digests the project was built from, their section and pitfall numbers,
or paths of the machine the docs were generated on. Thesis facts are cited as docs/thesis.md,
external facts as docs/references.md (both in the repository).

This file names the patterns, so it is the one file the scan leaves out (the formatter joins
adjacent string pieces, so they cannot be split to dodge the scan)."""

from __future__ import annotations

import re
from pathlib import Path

SELF = Path(__file__).resolve()
ROOT = SELF.parents[1]

# The same alternatives as the must-show grep.
OUTSIDE = re.compile(
    "|".join(
        (
            "NOTES" r"\.md",
            r"\bNOTES" r" (rule )?[0-9]",
            "_anchors" r"\.md",
            "px4_sitl_contract",
            "px4_simulator_api",
            "gopro_capture" r"\.md",
            "scale_out" r"\.md",
            "contract §",
            "pitfall [0-9]",
            "/work/",
            r"\.\." "/shared",
        )
    )
)
SUFFIXES = (".py", ".md", ".toml")
# Folders that are not the project's files: environments, caches, build and run outputs.
SKIP_DIRS = {
    ".venv",
    ".venv-gopro",  # GoPro's SDK's own venv (make setup-gopro)
    ".git",
    "__pycache__",
    ".pytest_cache",
    ".hypothesis",
    ".cache",
    "build",
    "dist",
    "out",
    "node_modules",
}


def project_files(root: Path) -> list[Path]:
    """Every .py, .md, .toml file and Makefile under `root`, outside the folders in SKIP_DIRS and
    egg-info folders."""
    found: list[Path] = []
    for path in sorted(root.rglob("*")):
        rel = path.relative_to(root)
        if any(part in SKIP_DIRS or part.endswith(".egg-info") for part in rel.parts[:-1]):
            continue
        if path.resolve() == SELF:
            continue
        if path.is_file() and (path.suffix in SUFFIXES or path.name == "Makefile"):
            found.append(path)
    return found


def outside_references(root: Path) -> list[str]:
    """`file:line: text` for every line that points outside the repository."""
    hits: list[str] = []
    for path in project_files(root):
        text = path.read_text(encoding="utf-8", errors="replace")
        for number, line in enumerate(text.splitlines(), start=1):
            if OUTSIDE.search(line):
                hits.append(f"{path.relative_to(root)}:{number}: {line.strip()}")
    return hits


def test_the_repository_points_only_at_its_own_documents() -> None:
    hits = outside_references(ROOT)
    assert not hits, (
        "references to documents outside the repository (say the fact, or cite "
        "docs/thesis.md / docs/references.md):\n" + "\n".join(hits)
    )


def test_the_check_finds_each_kind_of_outside_reference(tmp_path: Path) -> None:
    """The scan is not vacuous: each pattern is caught, in each kind of file it reads, and the
    skipped folders are skipped."""
    bad = [
        "see NOTES.md rule 4",
        "control_anchors.md section 1.2",
        "contract §3b",
        "(NOTES rule 6)",
        "(pitfall 9)",
        "/work/shared/thesis",
        "../shared/reference",
        "px4_simulator_api.md",
    ]
    for i, line in enumerate(bad):
        (tmp_path / f"m{i}.py").write_text(f"x = 1\n# {line}\n", encoding="utf-8")
    (tmp_path / "Makefile").write_text("# gopro_capture.md\n", encoding="utf-8")
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "a.md").write_text("ok\nscale_out.md\n", encoding="utf-8")
    (tmp_path / "pyproject.toml").write_text("# px4_sitl_contract\n", encoding="utf-8")
    (tmp_path / ".venv").mkdir()
    (tmp_path / ".venv" / "skip.py").write_text("# NOTES.md\n", encoding="utf-8")
    (tmp_path / "clean.py").write_text("# docs/thesis.md slip 4; docs/references.md P3b\n", encoding="utf-8")
    hits = outside_references(tmp_path)
    assert sorted(h.split(":")[0] for h in hits) == sorted(
        [f"m{i}.py" for i in range(len(bad))] + ["Makefile", str(Path("docs") / "a.md"), "pyproject.toml"]
    )
    assert all(":2:" in h for h in hits if h.startswith(("m", "docs")))
