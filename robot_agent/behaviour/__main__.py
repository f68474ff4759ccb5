"""Draw the behaviour's option graphs: ``python -m robot_agent.behaviour DIR``.

Writes ``option_graph.dot`` (the body's graph) and ``head_graph.dot`` into DIR, and an SVG
of each when Graphviz's ``dot`` is on the PATH (docs/behaviour.md shows them).
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from robot_agent.behaviour.head_options import HEAD_GRAPH
from robot_agent.behaviour.option_graph import to_dot
from robot_agent.behaviour.soccer_options import SOCCER_GRAPH


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 1:
        print("usage: python -m robot_agent.behaviour DIR", file=sys.stderr)
        return 2
    folder = Path(args[0])
    folder.mkdir(parents=True, exist_ok=True)
    dot = shutil.which("dot")
    for name, graph in (("option_graph", SOCCER_GRAPH), ("head_graph", HEAD_GRAPH)):
        source = folder / f"{name}.dot"
        source.write_text(to_dot(graph))
        if dot is not None:
            subprocess.run([dot, "-Tsvg", str(source), "-o", str(folder / f"{name}.svg")], check=True)
        print(f"wrote {source}" + (" and its SVG" if dot else " (no Graphviz dot: no SVG)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
