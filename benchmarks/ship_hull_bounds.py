"""Write the shipped arms' hull bounds and sphere covers into the package (``src/ease_of_reach/data/hulls``).

    .venv/bin/python benchmarks/ship_hull_bounds.py

:class:`~ease_of_reach.arm.spheres.HullBounds` (each collision hull's support along 100 directions,
its polytope, inner spheres and vertex graph: what the compiled collision pass reads) is built from
an arm's hulls in 0.3 s (the Panda, the UR5) to 1 s (the JACO) of CPU in the main process, and was
built again by every new user's first command and every empty ``ERS_CACHE_DIR``. The package now
ships the file of each shipped arm, under the same name the user cache uses (a digest of every
geometry's joint, placement and vertices and of the settings), so that a file built by other
libraries' versions (other hulls) is simply not found and is built as before. Run this after a
change of an arm file, of the pinned pinocchio / coal, or of ``HullBounds``; stale files in the
folder are removed. The files are compressed ``.npz`` with a checksum, no objects.

The arms' sphere covers (:meth:`~ease_of_reach.arm.spheres.SphereCover.from_arm`, 1–2.5 s of CPU to
build: qhull cuts each hull into pieces) are shipped the same way, as ``cover-<digest>-v1.npz``.
"""

from __future__ import annotations

import os
import sys
import tempfile
from pathlib import Path


def main() -> int:
    with tempfile.TemporaryDirectory(prefix="ers-bounds-") as tmp:
        os.environ["ERS_CACHE_DIR"] = tmp
        from ease_of_reach.arm.catalog import shipped_arm_names
        from ease_of_reach.arm.model import shared_arm
        from ease_of_reach.arm.spheres import HullBounds, SphereCover, packaged_bounds_dir
        from ease_of_reach.fileio import load_checked_npz, save_checked_npz

        out = Path(__file__).resolve().parents[1] / "src" / "ease_of_reach" / "data" / "hulls"
        if out.resolve() != packaged_bounds_dir().resolve():
            print(f"the package imported is not this checkout's ({packaged_bounds_dir()})", file=sys.stderr)
            return 2
        out.mkdir(parents=True, exist_ok=True)
        for old in [*out.glob("bounds-*.npz"), *out.glob("cover-*.npz")]:
            old.unlink()
        for name in shipped_arm_names():
            HullBounds.for_arm(shared_arm(name))
            SphereCover.from_arm(shared_arm(name))
            built = sorted([*Path(tmp, "hulls").glob("bounds-*.npz"), *Path(tmp, "hulls").glob("cover-*.npz")])
            for f in built:
                if not (out / f.name).exists():
                    save_checked_npz(out / f.name, True, **load_checked_npz(f, legacy_ok=False))
                    print(f"{name}: {out / f.name} ({(out / f.name).stat().st_size / 1e3:.0f} kB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
