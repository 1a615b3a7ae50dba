"""Write the hand-made scene structures to scenes/special/<name>.json.

Usage::

    python tools/make_special_scenes.py [--out DIR]

The scenes come from :func:`mrcr_ompl.generate.special_scenes`: ``blocked-pair``
(the seed paper's two-robot lookahead dependency), ``boxed-in`` (one object boxed in
by four free neighbours) and ``exit-<side>-k2-n5`` (one scattered layout with its
exit on each wall). The files are rewritten from code, so running this again gives
the same bytes. The paper-style clutter/scattered suites are written elsewhere, with
a feasibility check.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mrcr_ompl.generate import special_scenes

DEFAULT_OUT = Path(__file__).resolve().parent.parent / "scenes" / "special"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="folder to write into (default: scenes/special)")
    arguments = parser.parse_args(argv)
    arguments.out.mkdir(parents=True, exist_ok=True)
    for scene in special_scenes():
        path = arguments.out / f"{scene.name}.json"
        scene.save(path)
        print(f"{path}: {len(scene.robots)} robots, {len(scene.objects)} objects, exit {scene.exit.side}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
