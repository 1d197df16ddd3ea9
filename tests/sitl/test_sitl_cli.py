"""`sitl run` arguments: PX4 SITL port layout, instance offsets, clear errors with exit status 2."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest

from sitl.cli import parse_config
from sitl.config import THESIS_FIELD_LAT_DEG, THESIS_FIELD_LON_DEG, AppConfig, ConfigError, Home

from .sitl_harness import REPO


def parse(*argv: str) -> AppConfig:
    return parse_config(["run", *argv])


def test_defaults_are_px4_sitl_instance_0_at_the_thesis_field():
    cfg = parse()
    assert (cfg.system_id, cfg.gcs_local_port, cfg.gcs_remote_port) == (1, 18570, 14550)
    assert (cfg.api_local_port, cfg.api_remote_port) == (14580, 14540)
    # 10°25'23.7084" N, 37°53'17.4702" E (thesis Section 1), independently converted.
    assert pytest.approx(10.423252333, abs=1e-9) == THESIS_FIELD_LAT_DEG
    assert pytest.approx(37.888186167, abs=1e-9) == THESIS_FIELD_LON_DEG
    assert cfg.home == Home()
    assert cfg.speed == 1.0 and cfg.controller == "fuzzy-stsmc" and cfg.estimator == "ekf"
    assert math.isinf(cfg.duration_s)


def test_instance_offsets_ports_and_system_id_as_px4_does():
    cfg = parse("--instance", "2")
    assert cfg.system_id == 3
    assert (cfg.gcs_local_port, cfg.gcs_remote_port) == (18572, 14550)
    assert (cfg.api_local_port, cfg.api_remote_port) == (14582, 14542)
    cfg = parse("--instance", "2", "--api-port", "15000", "--gcs-bind-port", "0")
    assert cfg.api_remote_port == 15000 and cfg.gcs_local_port == 0


def test_options_parse_into_the_config():
    key = "ab" * 32
    cfg = parse(
        "--home",
        "1.5,-2.25,100",
        "--speed",
        "max",
        "--plant",
        "thesis",
        "--controller",
        "pid",
        "--wind",
        "3,270,1",
        "--sensor-noise",
        "none",
        "--estimator",
        "truth",
        "--signing-key",
        key,
        "--seed",
        "7",
        "--duration",
        "12.5",
        "--log",
        "x.npz",
        "--log-rate",
        "250",
    )
    assert cfg.home == Home(1.5, -2.25, 100.0)
    assert cfg.speed == 0.0 and cfg.plant == "thesis" and cfg.controller == "pid"
    assert (cfg.wind.speed_m_s, cfg.wind.from_deg, cfg.wind.gust_m_s) == (3.0, 270.0, 1.0)
    assert cfg.signing_key == bytes.fromhex(key) and cfg.seed == 7 and cfg.duration_s == 12.5
    assert cfg.log_rate_hz == 250.0


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--home", "91,0,0"], "latitude"),
        (["--home", "1,2"], "LAT,LON,ALT"),
        (["--home", "a,b,c"], "numbers"),
        (["--speed", "-1"], "speed"),
        (["--speed", "fast-ish"], "speed"),
        (["--gcs-port", "70000"], "port"),
        (["--controller", "lqr"], "invalid choice"),
        (["--signing-key", "abcd"], "32 bytes"),
        (["--signing-key", "zz" * 32], "hexadecimal"),
        (["--wind", "50"], "wind speed"),
        (["--instance", "300"], "instance"),
        (["--log", "flight.txt"], ".npz or .csv"),
        (["--log-rate", "300"], "divide 1000"),
        (["--duration", "0"], "> 0"),
    ],
)
def test_bad_arguments_exit_2_with_a_message_naming_the_problem(argv, message, capsys):
    with pytest.raises(SystemExit) as exc:
        parse(*argv)
    assert exc.value.code == 2
    assert message in capsys.readouterr().err


def test_config_validation_without_the_parser():
    with pytest.raises(ConfigError, match="--estimator"):
        AppConfig(estimator="ukf")
    with pytest.raises(ConfigError, match="--signing-key"):
        AppConfig(signing_key=b"short")


def test_console_script_reports_bad_arguments_with_status_2():
    proc = subprocess.run(
        [sys.executable, "-m", "sitl.cli", "run", "--home", "0,0"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert "sitl run: error: argument --home" in proc.stderr and "LAT,LON,ALT" in proc.stderr
