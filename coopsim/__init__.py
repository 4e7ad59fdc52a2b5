"""Cross-layer basics every package may import: the error hierarchy, atomic writes, input checks (no engine)."""
