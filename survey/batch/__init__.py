"""Batch counting of a season's photos (`survey count-batch`): manifest, decode and detector
stages on the serial or Ray engine, idempotent results store, per-field aggregation."""
