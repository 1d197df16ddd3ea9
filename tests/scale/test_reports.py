"""The generated sections (robustness in reproduction.md, measured engines in scale.md) and the
sweep command line's errors."""

from __future__ import annotations

import math

import pytest

from flightcore.cli import main as flightcore_main
from flightcore.sweep import ROW_COLUMNS, SweepConfig, parse_vary, plot_sweep
from tools.reports.robustness import END, START, section, splice


def _rows(config: SweepConfig) -> list[dict]:
    rows = []
    for case in config.cases():
        r = dict.fromkeys(ROW_COLUMNS, 0.0)
        r.update(
            run_id=case.run_id,
            controller=case.controller,
            scenario=case.scenario,
            plant=case.plant,
            seed=case.seed,
            mass_kg=case.mass_kg,
            wind_m_s=case.wind_m_s,
            wind_from_deg=case.wind_from_deg,
            gust_m_s=case.gust_m_s,
            wind_seed=case.wind_seed,
            fault_ticks=0,
            failsafe=False,
            crashed=case.run_id == 0 and case.controller == "pid",
            outcome="ok",
        )
        r.update(
            {
                c: (math.nan if r["crashed"] else 0.1 * (case.run_id + 1))
                for c in ROW_COLUMNS
                if c.startswith(("itae_", "max_err_", "tv_"))
            }
        )
        rows.append(r)
    return rows


def test_robustness_section_replaces_its_markers_only(tmp_path):
    config = SweepConfig("spiral-cylinder", ("stsmc", "pid"), 4, parse_vary("mass=0.5:1.2,wind=0:6"))
    rows = _rows(config)
    text = section(config, rows, "figures", [{"engine": "serial", "flown": 8, "wall_s": 12.0}], 200)
    assert text.startswith(START) and text.endswith(END)
    assert "4 runs x 2 controllers = 8 flights" in text and "instead of 200" in text
    assert "pid 1" in text and "| stsmc" in text and "8 flights, 12 s wall on the serial" in text
    doc = tmp_path / "reproduction.md"
    doc.write_text("# Report\n\nbody\n")
    splice(doc, text)
    splice(doc, text.replace("8 flights", "EIGHT flights"))
    out = doc.read_text()
    assert out.startswith("# Report\n\nbody\n") and out.count(START) == 1 and "EIGHT" in out
    written = plot_sweep(rows, config, tmp_path, prefix="r")
    assert [p.name for p in written] == ["r_itae.png", "r_failures.png"]
    assert all(p.stat().st_size > 5000 for p in written)


def test_scale_doc_splice_needs_markers(tmp_path):
    from benchmarks.scale import END as E
    from benchmarks.scale import START as S
    from benchmarks.scale import splice as scale_splice

    doc = tmp_path / "scale.md"
    doc.write_text(f"a\n{S}\nold\n{E}\nb\n")
    scale_splice(doc, "new table")
    assert doc.read_text() == f"a\n{S}\nnew table\n{E}\nb\n"
    doc.write_text("no markers")
    with pytest.raises(SystemExit, match="markers"):
        scale_splice(doc, "x")


@pytest.mark.parametrize(
    "args, message",
    [
        (["--controllers", "stsmc,nope", "--runs", "2"], "unknown controller"),
        (["--controllers", "stsmc", "--runs", "2", "--vary", "mass=2:1"], "LOW <= HIGH"),
        (["--controllers", "stsmc", "--runs", "0"], "positive integer"),
        (["--controllers", "stsmc", "--runs", "2", "--plant", "nope"], "unknown plant"),
    ],
)
def test_sweep_cli_errors_name_the_problem(args, message, tmp_path, capsys):
    rc = flightcore_main(["sweep", "--scenario", "spiral-cylinder", "--out", str(tmp_path), *args])
    assert rc == 2 and message in capsys.readouterr().err


def test_serial_sweep_runs_without_ray_and_flightcore_imports_no_sitl(tmp_path):
    import json
    import os
    import subprocess
    import sys

    code = (
        "import sys\n"
        "import flightcore.engine, flightcore.sweep, flightcore.sweep_cli, tools.reports.robustness\n"
        "bad = sorted({m.split('.')[0] for m in sys.modules} & {'sitl', 'survey', 'ray'})\n"
        "assert not bad, f'flightcore imported {bad}'\n"
        "from flightcore.cli import main\n"
        "rc = main(sys.argv[1:])\n"
        "assert 'ray' not in sys.modules, 'the serial engine imported ray'\n"
        "sys.exit(rc)\n"
    )
    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            code,
            "sweep",
            "--scenario",
            "spiral-cylinder",
            "--controllers",
            "pid",
            "--runs",
            "2",
            "--duration",
            "1",
            "--vary",
            "wind=0:3",
            "--out",
            str(tmp_path),
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": os.getcwd()},
    )
    assert proc.returncode == 0, proc.stderr
    out = json.loads(proc.stdout)
    assert out["timing"]["flown"] == 2 and out["summary"][0]["flights"] == 2


class _FakeRay:
    """Records ray.init's arguments (flightcore.engine.ray_session's contract, no cluster)."""

    def __init__(self) -> None:
        self.init_kwargs: dict = {}
        self.shut_down = False

    def is_initialized(self) -> bool:
        return False

    def init(self, **kwargs) -> None:
        self.init_kwargs = kwargs

    def shutdown(self) -> None:
        self.shut_down = True


def test_ray_session_without_address_starts_its_own_cluster(monkeypatch):
    """Never the cluster another process on the machine started: ray.init(address=None) would
    join that one (and refuse num_cpus), so no address means address="local"."""
    from flightcore import engine

    fake = _FakeRay()
    monkeypatch.setattr(engine, "import_ray", lambda: fake)
    monkeypatch.delenv("RAY_ADDRESS", raising=False)
    with engine.ray_session(num_cpus=2):
        assert fake.init_kwargs["address"] == "local" and fake.init_kwargs["num_cpus"] == 2
    assert fake.shut_down
    fake = _FakeRay()
    monkeypatch.setattr(engine, "import_ray", lambda: fake)
    monkeypatch.setenv("RAY_ADDRESS", "ray://head:10001")
    with engine.ray_session(num_cpus=2):
        assert fake.init_kwargs["address"] == "ray://head:10001" and "num_cpus" not in fake.init_kwargs
