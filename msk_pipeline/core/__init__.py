"""The pure computational core: arrays and dataclasses in, arrays out; no files, no CLI."""
