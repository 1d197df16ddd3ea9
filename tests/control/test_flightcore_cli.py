"""`flightcore` CLI through main(argv): JSON keys, CSV log, compare, plots, bad input -> exit 2."""

from __future__ import annotations

import csv
import json
import subprocess
import sys

import pytest

from flightcore.cli import main
from flightcore.loop import CSV_BASE_COLUMNS

AXES = ["x", "y", "z", "phi", "theta", "psi"]


def run(capsys, *argv):
    rc = main(list(argv))
    out = capsys.readouterr()
    return rc, out.out, out.err


def test_sim_json_keys(capsys):
    rc, out, _ = run(
        capsys, "sim", "--trajectory", "spiral-infinity", "--controller", "stsmc", "--duration", "2", "--json"
    )
    assert rc == 0
    d = json.loads(out)
    for key in ("itae", "iae", "rmse", "max_error"):
        assert sorted(d[key]) == sorted(AXES)
    for a in AXES:  # how the four error integrals bound each other over a 2 s flight (t <= 2 s)
        assert 0.0 < d["rmse"][a] <= d["max_error"][a]
        assert d["iae"][a] <= 2.0 * d["max_error"][a] * (1 + 1e-9)
        assert d["itae"][a] <= 2.0 * d["iae"][a] * (1 + 1e-9)
    for key in ("chattering", "effort", "sim_time_s", "wall_time_s"):
        assert key in d
    assert d["sim_time_s"] == pytest.approx(2.0)
    assert set(d["chattering"]) == {"u1", "u2", "u3", "u4"}


def test_sim_table_log_and_plots(capsys, tmp_path):
    log = tmp_path / "flight.csv"
    rc, out, err = run(
        capsys,
        "sim",
        "--trajectory",
        "hover",
        "--controller",
        "smc",
        "--duration",
        "1",
        "--plant",
        "full",
        "--log",
        str(log),
        "--plot",
        str(tmp_path / "png"),
    )
    assert rc == 0
    assert "| axis" in out and "ITAE" in out and "TV / s" in out
    with open(log) as f:
        header = next(csv.reader(f))
    assert tuple(header[:21]) == CSV_BASE_COLUMNS
    assert "k_x" in header and header[-2:] == ["s_psi", "mass_kg"]
    pngs = sorted(p.name for p in (tmp_path / "png").glob("*.png"))
    assert pngs == ["control_inputs.png", "path_3d.png", "tracking.png", "virtual_inputs.png"]


def test_sim_scenario_sets_mass_and_disturbance(capsys):
    rc, out, _ = run(
        capsys,
        "sim",
        "--scenario",
        "spiral-cylinder-heavy",
        "--controller",
        "pid",
        "--duration",
        "1",
        "--json",
    )
    d = json.loads(out)
    assert rc == 0 and d["true_mass_kg"] == 1.0 and d["controller_mass_kg"] == 0.65
    rc, out, _ = run(capsys, "sim", "--scenario", "square-disturbed", "--duration", "1", "--json")
    assert json.loads(out)["disturbance"] == "thesis"


def test_compare_json_and_table(capsys):
    rc, out, _ = run(
        capsys,
        "compare",
        "--trajectory",
        "spiral-cylinder",
        "--duration",
        "1",
        "--controllers",
        "smc,stsmc,pid",
        "--json",
    )
    d = json.loads(out)
    assert rc == 0 and list(d) == ["smc", "stsmc", "pid"]
    assert sorted(d["pid"]["itae"]) == sorted(AXES)
    rc, out, _ = run(
        capsys, "compare", "--scenario", "spiral-infinity", "--duration", "1", "--controllers", "stsmc,pid"
    )
    assert rc == 0 and "| controller" in out and "stsmc" in out and "pid" in out


@pytest.mark.parametrize(
    "argv, message",
    [
        (["sim", "--trajectory", "hover", "--controller", "nope"], "unknown controller"),
        (["sim", "--trajectory", "hover", "--duration", "-3"], "positive"),
        (["sim", "--trajectory", "hover", "--mass", "nan"], "positive"),
        (["sim", "--trajectory", "hover", "--plant", "balloon"], "unknown plant"),
        (["sim", "--trajectory", "hover", "--disturbance", "storm"], "unknown disturbance"),
        (["sim", "--trajectory", "moon"], "invalid choice"),
        (["sim"], "required"),
        (["compare", "--trajectory", "hover", "--controllers", "stsmc,nope"], "unknown controller"),
        (["compare", "--trajectory", "hover", "--controllers", ","], "at least one"),
    ],
)
def test_bad_input_exits_2_with_a_message(capsys, argv, message):
    rc, out, err = run(capsys, *argv)
    assert rc == 2
    assert message in err


def test_verify_model_json(capsys):
    rc, out, _ = run(capsys, "verify-model", "--json")
    d = json.loads(out)
    assert rc == 0 and set(d) == {"hover", "rise", "descend", "roll", "pitch", "yaw"}
    assert d["hover"]["rotor_speeds_rad_s"][0] == pytest.approx(225.7, abs=0.1)


def test_console_entry_point_runs():
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "flightcore.cli",
            "sim",
            "--trajectory",
            "hover",
            "--duration",
            "0.5",
            "--json",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "itae" in json.loads(r.stdout)
