"""The subcommands register on an argparse parser, and importing them needs no torch."""

from __future__ import annotations

import argparse
import subprocess
import sys


def test_register_functions_add_subcommands_with_handlers():
    from survey import training, yield_model
    from survey.counting import cli as count_cli
    from survey.service import cli as serve_cli

    parser = argparse.ArgumentParser(prog="survey")
    sub = parser.add_subparsers(dest="command", required=True)
    for mod in (training, count_cli, yield_model, serve_cli):
        mod.register(sub)
    for argv in (
        ["train", "--data", "d.yaml", "--epochs", "1"],
        ["count", "x.jpg", "--weights", "w.pt"],
        ["yield", "--density", "375", "--kernels-per-head", "28", "--kernel-weight-g", "0.034"],
        ["serve", "--port", "0", "--detector", "blob"],
    ):
        args = parser.parse_args(argv)
        assert callable(args.func)
    args = parser.parse_args(
        ["yield", "--density", "375", "--kernels-per-head", "28", "--kernel-weight-g", "0.034"]
    )
    assert args.func(args) == 0


def test_importing_the_cli_modules_does_not_import_torch():
    code = (
        "import sys; import survey.training, survey.yield_model, survey.counting.cli, "
        "survey.service.cli, survey.synthetic, benchmarks.counting; "
        "bad = [m for m in ('torch', 'ultralytics', 'cv2') if m in sys.modules]; "
        "assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True, timeout=60)


def test_network_guard_blocks_non_loopback_before_any_packet(no_network):
    import socket

    import pytest

    s = socket.socket()
    try:
        with pytest.raises(AssertionError, match="network access"):
            s.connect(("203.0.113.7", 80))  # TEST-NET-3: refused by the guard, never sent
    finally:
        s.close()
    with pytest.raises(AssertionError, match="DNS lookup"):
        socket.getaddrinfo("github.com", 443)
    assert no_network == ["203.0.113.7", "github.com"]
    socket.getaddrinfo("127.0.0.1", 80)  # loopback stays allowed
