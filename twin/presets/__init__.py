"""Bundled parameter presets (TOML overrides applied on top of the dataclass defaults)."""
