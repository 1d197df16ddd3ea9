"""Issue 16 finding 16: `flightcore sim` checks every argument up front.

Expected behaviour (argparse's convention, kept by this CLI's docstring: a bad argument exits with
status 2 and a message naming the problem; the project brief: bad input gets a clear error, never
a crash, and long work shows progress): each of these is refused before the flight, in well under a
second, instead of a traceback after it, a hang, or unbounded memory; the CSV log is written while
the flight runs, not only at its end.
"""

from __future__ import annotations

import signal

import pytest

from flightcore import experiment
from flightcore.cli import main


def _bounded(argv, limit_s: float = 20.0):
    def _expired(*_):
        raise TimeoutError(f"flightcore {' '.join(argv)} still running after {limit_s} s")

    old = signal.signal(signal.SIGALRM, _expired)
    signal.setitimer(signal.ITIMER_REAL, limit_s)
    try:
        return main(list(argv))
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)


def _refused(capsys, *extra, words=()):
    try:
        rc = _bounded(["sim", "--trajectory", "hover", "--duration", "1", *extra])
    except Exception as exc:  # a traceback is what the finding is about
        pytest.fail(f"{type(exc).__name__}: {exc}")
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "error" in err and all(w in err for w in words), err
    return err


@pytest.mark.parametrize(
    "extra,words",
    [
        (["--duration", "1e9"], ["ticks"]),
        (["--plant-rate", "1e9"], ["plant rate"]),
        (["--inner-rate", "1e9"], ["exceed the plant rate"]),
        (["--plant-rate", "3"], ["exceed the plant rate"]),
        (["--mass", "100"], ["mass"]),
    ],
)
def test_f16_bad_flight_arguments_exit_2_before_flying(capsys, extra, words):
    """--duration 1e9 never ended (+25 MB/s), --plant-rate 1e9 hung, --inner-rate 1e9 /
    --plant-rate 3 raised ValueError, --mass 100 ParameterError: each is now exit 2 with the reason."""
    _refused(capsys, *extra, words=words)


def test_f16_impossible_log_and_plot_paths_exit_2_before_flying(capsys, tmp_path, monkeypatch):
    """--log / --plot to an impossible path or a directory raised OSError (for --log after the
    whole flight). Checked up front: the flight is never started."""
    flown = []
    monkeypatch.setattr(experiment, "simulate", lambda *a, **k: flown.append(1))
    a_file = tmp_path / "file.txt"
    a_file.write_text("x")
    _refused(capsys, "--log", str(tmp_path), words=["--log"])
    _refused(capsys, "--log", str(a_file / "x.csv"), words=["--log"])
    _refused(capsys, "--plot", str(a_file), words=["--plot"])
    _refused(capsys, "--plot", str(a_file / "sub"), words=["--plot"])
    assert flown == []


def test_f16_the_log_is_streamed_while_flying(tmp_path, capsys, monkeypatch):
    """The CSV grows during the flight (one block per simulated second here), and the file holds
    every tick once the flight ends."""
    log = tmp_path / "flight.csv"
    sizes = []
    real = experiment.simulate

    def watching(*a, **k):
        k["on_tick"] = lambda t: (
            sizes.append(log.stat().st_size if log.exists() else 0) if abs(t - round(t)) < 1e-9 else None
        )
        return real(*a, **k)

    monkeypatch.setattr(experiment, "simulate", watching)
    monkeypatch.setattr(experiment, "LOG_CHUNK_S", 1.0)
    assert main(["sim", "--trajectory", "hover", "--duration", "3", "--log", str(log), "--json"]) == 0
    assert sizes[1] > 0 and sizes[2] > sizes[1], sizes  # written at 1 s, grown by 2 s
    rows = log.read_text().splitlines()
    assert len(rows) == 1 + 3000


# --- the rest of the class: every argument at its edges ------------------------------------------
_SIM = ["sim", "--trajectory", "hover"]
_EDGES = [
    _SIM + ["--duration", "0"],
    _SIM + ["--duration", "-1"],
    _SIM + ["--duration", "nan"],
    _SIM + ["--duration", "inf"],
    _SIM + ["--duration", "1e-9"],
    _SIM + ["--duration", "601"],
    _SIM + ["--duration", "1", "--plant-rate", "0"],
    _SIM + ["--duration", "1", "--plant-rate", "nan"],
    _SIM + ["--duration", "1", "--plant-rate", "1e-9"],
    _SIM + ["--duration", "1", "--plant-rate", "999.9"],
    _SIM + ["--duration", "1", "--outer-rate", "1e9"],
    _SIM + ["--duration", "1", "--outer-rate", "1e-9"],
    _SIM + ["--duration", "1", "--inner-rate", "0.001"],
    _SIM + ["--duration", "1", "--mass", "1e-9"],
    _SIM + ["--duration", "1", "--mass", "1e9"],
    _SIM + ["--duration", "1", "--mass", "nan"],
    _SIM + ["--duration", "1", "--controller", "nonexistent"],
    _SIM + ["--duration", "1", "--plant", "nope"],
    _SIM + ["--duration", "1", "--disturbance", "nope"],
    _SIM + ["--scenario", "x"],
    ["sim", "--trajectory", "hover", "--scenario", "a"],
    _SIM + ["--duration", "1", "--log", ""],
    _SIM + ["--duration", "1", "--plot", ""],
    _SIM + ["--duration", "1", "--log", "/proc/x.csv"],
    _SIM + ["--duration", "1", "--plot", "/proc/figs"],
    ["compare", "--trajectory", "hover", "--controllers", ""],
    ["compare", "--trajectory", "hover", "--controllers", ",,,"],
    ["compare", "--trajectory", "hover", "--controllers", "stsmc,nonexistent"],
    ["compare", "--trajectory", "hover", "--controllers", "stsmc", "--duration", "1e9"],
    ["compare", "--trajectory", "hover", "--controllers", "stsmc", "--plant-rate", "3"],
    ["compare", "--trajectory", "hover", "--controllers", "stsmc", "--mass", "100"],
    ["verify-model", "--plant", "nope"],
]


@pytest.mark.parametrize("argv", _EDGES, ids=lambda a: " ".join(a)[:70])
def test_hostile_flightcore_arguments_answer_quickly_with_a_reason(argv, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    try:
        rc = _bounded(argv)
    except Exception as exc:
        pytest.fail(f"{type(exc).__name__}: {exc}")
    err = capsys.readouterr().err
    assert rc in (0, 1, 2) and "Traceback" not in err
    if rc == 2:
        assert "error" in err
