"""Benchmarks above the runtime packages: they may import any of them, nothing in the runtime
packages imports these, and they are not part of the installed wheel. `make bench` runs
`benchmarks.suite` (the flight core, the plants, the fuzzy evaluator, `sitl run`, counting) and then
`benchmarks.scale`; `benchmarks.gopro` measures the GoPro capture protocol against the fake HERO9."""
