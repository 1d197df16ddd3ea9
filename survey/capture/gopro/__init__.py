"""GoPro HERO9 Black and later over Open GoPro: the `Camera` backend through GoPro's own SDK,
`open-gopro` (`sdk_backend`, the `gopro` extra, in its own venv: `make setup-gopro`), the Open GoPro
message encoders and packet framing (`protocol`), a loopback fake HERO9 for tests and the bench
(`fake`) and its plugs into the SDK's BLE and Wi-Fi seams (`sdk_loopback`)."""
