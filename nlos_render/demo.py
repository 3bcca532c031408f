"""``make demo``: render the paper's default scene and a glyph, print where the outputs are."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

RUNS = {
    "outputs/demo/units": ["transport.report_conditioning=true"],
    "outputs/demo/glyph_K": ["target=glyph", "target.glyph=K", "scene.target.cells=[32,32]"],
}


def main() -> int:
    for outdir, overrides in RUNS.items():
        cmd = [
            sys.executable,
            "-m",
            "nlos_render.cli.render",
            f"hydra.run.dir={outdir}",
            *overrides,
        ]
        print("$ nlos-render", " ".join(overrides), flush=True)
        rc = subprocess.call(cmd)
        if rc:
            return rc
        print(f"  look at {Path(outdir) / 'stack.png'} and {Path(outdir) / 'target.png'}\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
