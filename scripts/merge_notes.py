#!/usr/bin/env python
"""Append the per-area notes of docs/notes/ to docs/interpretation.md (headings demoted).

The part of docs/interpretation.md above the marker line is kept; everything
below it is regenerated from docs/notes/*.md in a fixed order.
"""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MARKER = "<!-- notes below are merged from docs/notes/ by scripts/merge_notes.py -->"
ORDER = ["dynamics", "mesh_cleaning", "mesh_geometry", "obstacle_set", "validation", "sensitivity", "robustness"]


def main() -> None:
    target = ROOT / "docs" / "interpretation.md"
    head = target.read_text(encoding="utf-8").split(MARKER)[0].rstrip() + "\n\n" + MARKER + "\n"
    parts = []
    notes = {p.stem: p for p in (ROOT / "docs" / "notes").glob("*.md")}
    for name in ORDER + sorted(set(notes) - set(ORDER)):
        if name not in notes:
            continue
        text = notes[name].read_text(encoding="utf-8")
        lines = [("#" + ln if ln.startswith("#") else ln) for ln in text.splitlines()]
        parts.append("\n".join(lines).strip() + f"\n\n*(source: `docs/notes/{name}.md`)*\n")
    target.write_text(head + "\n" + "\n".join(parts), encoding="utf-8")
    print(f"wrote {target}")


if __name__ == "__main__":
    main()
