"""Pipeline stages: each reads its inputs, calls the core, and writes its artefacts."""
