"""docs/capture_gopro_bench.md from `benchmarks.gopro`'s results (the page's prose:
docs/templates/capture_gopro_bench.md)."""

from __future__ import annotations

from typing import Any

from tools.templates import render


def to_markdown(r: dict[str, Any], command: str) -> str:
    """The page for the results `r` of `benchmarks.gopro.run`, written by `command`."""
    m = r["median"]
    last = r["shots"][-1]
    nw = r["no_workaround"]
    return render(
        "capture_gopro_bench.md",
        command=command,
        sdk=r["sdk"],
        encoding_s=r["encoding_s"],
        shots=len(r["shots"]),
        open_ms=r["open_s"] * 1000,
        cohn_queries=r["cohn_queries_with_workaround"],
        shot_wire="\n".join(last["wire"]),
        ble_bytes=last["ble_bytes_written"],
        shutter_to_ack_ms=m["shutter_to_ack_s"] * 1000,
        ack_to_file_ms=m["ack_to_file_s"] * 1000,
        trigger_ms=m["trigger_s"] * 1000,
        download_ms=m["download_s"] * 1000,
        total_ms=m["total_s"] * 1000,
        open_wire="\n".join(r["open_wire"]),
        http_refused=r["http_refused_while_encoding"],
        keep_alives=r["keep_alives"],
        nw_bound_s=nw["bound_s"],
        nw_outcome=(
            f"opened after {nw['s']:.2f} s"
            if nw["opened"]
            else f"not open; the backend's error came after {nw['s']:.2f} s: “{nw['error']}”"
        ),
    )
