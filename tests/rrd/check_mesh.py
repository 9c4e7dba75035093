#!/usr/bin/env python3
"""A URDF mesh reaches the recording: the arm's base box is swapped for an STL mesh (a cube,
scaled to the box) referenced as package://achilles/meshes/base.stl; `fulcrum run` records it;
rerun's Python API must find an Asset3D with the URDF's scale on the base link's shape entity
and no warning.

    check_mesh.py FULCRUM_BINARY REPO_ROOT
Run by .ci/run in the virtual environment with rerun-sdk pinned to Cargo.lock's rerun.
"""

import subprocess
import sys
import tempfile
from pathlib import Path

BOX = '<collision><origin xyz="0 0 0.05"/><geometry><box size="0.2 0.2 0.1"/></geometry></collision>'
MESH = (
    '<collision><origin xyz="0 0 0.05"/><geometry>'
    '<mesh filename="package://achilles/meshes/base.stl" scale="0.1 0.1 0.05"/>'
    "</geometry></collision>"
)


def cube_stl() -> str:
    v = [(x, y, z) for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1),
             (2, 3, 7), (2, 7, 6), (0, 2, 6), (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    out = ["solid cube"]
    for f in faces:
        out.append(" facet normal 0 0 0\n  outer loop")
        out.extend("   vertex %d %d %d" % v[i] for i in f)
        out.append("  endloop\n endfacet")
    out.append("endsolid cube")
    return "\n".join(out) + "\n"


def main() -> int:
    fulcrum, root = sys.argv[1], Path(sys.argv[2])
    from rerun.experimental import RrdReader

    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "urdf/meshes").mkdir(parents=True)
        (tmp / "scenes").mkdir()
        urdf = (root / "urdf/achilles.urdf").read_text()
        if urdf.count(BOX) != 1:
            print("check_mesh.py: the base box of urdf/achilles.urdf changed", file=sys.stderr)
            return 1
        (tmp / "urdf/achilles.urdf").write_text(urdf.replace(BOX, MESH))
        (tmp / "urdf/meshes/base.stl").write_text(cube_stl())
        (tmp / "scenes/circle.toml").write_text((root / "scenes/circle.toml").read_text())
        subprocess.run(
            [fulcrum, "run", str(tmp / "scenes/circle.toml"), "--duration", "0.5",
             "--no-csv", "--out", str(tmp / "out")],
            check=True, stdout=subprocess.DEVNULL,
        )
        table = RrdReader(str(tmp / "out/circle.rrd")).stream().collect().reader(index="step").to_arrow_table()
        names = table.column_names
        blob = "/world/robot/base/shape_0:Asset3D:blob"
        scale = "/world/robot/base/shape_0:Transform3D:scale"
        if blob not in names or scale not in names:
            base = [n for n in names if n.startswith("/world/robot/base/") or n.startswith("/warnings")]
            print(f"check_mesh.py: no mesh on the base link (base and warning columns: {base})", file=sys.stderr)
            return 1
        scales = [s for s in table.column(scale).to_pylist() if s]
        got = [round(float(c), 6) for c in scales[0][0]]
        if got != [0.1, 0.1, 0.05]:
            print(f"check_mesh.py: mesh scale {got}, expected [0.1, 0.1, 0.05]", file=sys.stderr)
            return 1
        if any("warnings" in n for n in names):
            print("check_mesh.py: the recording holds a warning", file=sys.stderr)
            return 1
    print("check_mesh.py: the URDF's STL mesh is in the recording, with its scale")
    return 0


if __name__ == "__main__":
    sys.exit(main())
