"""Every TOML the project reads goes through flightcore.tomlfile.read_toml: a missing, unreadable,
non-UTF-8 or malformed file is the loader's own clear error naming the file (before, a non-UTF-8
file escaped all five loaders as a bare UnicodeDecodeError)."""

from __future__ import annotations

import pytest

from flightcore.control.gains import GainError, load_gains
from flightcore.fuzzy.config import FuzzyConfigError, load_config
from flightcore.params import ParameterError, VehicleParams
from flightcore.tomlfile import read_toml
from sitl.app import AppError, load_params_file

LOADERS = [
    (load_gains, GainError),
    (load_config, FuzzyConfigError),
    (VehicleParams.from_toml, ParameterError),
    (load_params_file, AppError),
]


@pytest.fixture
def files(tmp_path):
    bad_utf8 = tmp_path / "latin1.toml"
    bad_utf8.write_bytes('name = "Yebokla \xe9"\n'.encode("latin-1"))
    malformed = tmp_path / "broken.toml"
    malformed.write_text("this is = not toml [\n")
    return {"not UTF-8": bad_utf8, "not valid TOML": malformed}


@pytest.mark.parametrize("loader, error", LOADERS)
def test_bad_files_are_the_loaders_error_naming_the_file(loader, error, files, tmp_path):
    for expected, path in files.items():
        with pytest.raises(error, match=expected) as info:
            loader(str(path))
        assert path.name in str(info.value)
    with pytest.raises(error, match="not found"):
        loader(str(tmp_path / "missing.toml"))


def test_read_toml_messages(tmp_path):
    (tmp_path / "ok.toml").write_text("a = 1\n[b]\nc = 'x'\n")
    assert read_toml(tmp_path / "ok.toml", ValueError) == {"a": 1, "b": {"c": "x"}}
    with pytest.raises(ValueError, match=r"^--params x: gains file not found$"):
        read_toml(tmp_path / "nope.toml", ValueError, "gains file", label="--params x")
    with pytest.raises(ValueError, match="cannot read"):
        read_toml(tmp_path, ValueError)  # a folder


def test_yield_config_file_errors(files, capsys):
    from survey.yield_model import main

    for expected, path in files.items():
        assert main(["--config", str(path)]) == 2
        assert expected in capsys.readouterr().err
