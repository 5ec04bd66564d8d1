"""Write the small meshes under tests/data/meshes/ that the surface tests read (run from anywhere; deterministic).

Every vertex is a multiple of 0.25 mm, so at spacings 0.25 and 0.5 mm the vertices, the axis-parallel edges
and the diagonals fall exactly on grid nodes and lines and every height is exact in float32 (STL).
"""

import os
import zipfile

import numpy as np
import trimesh

HERE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "meshes")


def box(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    return trimesh.creation.box(extents=hi - lo, transform=trimesh.transformations.translation_matrix((lo + hi) / 2))


def pyramid() -> trimesh.Trimesh:
    """Square pyramid: base 0..4 x 0..4 at z = 0, apex (2, 2, 3)."""
    v = np.array([[0, 0, 0], [4, 0, 0], [4, 4, 0], [0, 4, 0], [2, 2, 3]], float)
    f = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4], [0, 2, 1], [0, 3, 2]])
    return trimesh.Trimesh(v, f, process=False)


def step() -> trimesh.Trimesh:
    """Two touching boxes: 0..2 x 0..3 up to z = 2, 2..4 x 0..3 up to z = 1 (a vertical step at x = 2)."""
    return trimesh.util.concatenate([box((0, 0, 0), (2, 3, 2)), box((2, 0, 0), (4, 3, 1))])


def mushroom() -> trimesh.Trimesh:
    """A stem 1.5..2.5 square, z 0..2, under a cap 0..4 x 0..4, z 2..2.75: the cap overhangs the stem."""
    return trimesh.util.concatenate([box((1.5, 1.5, 0), (2.5, 2.5, 2)), box((0, 0, 2), (4, 4, 2.75))])


def frame() -> trimesh.Trimesh:
    """A 4 x 4 frame 1 mm high around a 1 x 1.5 mm hole (x 1.5..2.5, y 1..2.5): the top is NaN inside the hole."""
    return trimesh.util.concatenate([box((0, 0, 0), (4, 1, 1)), box((0, 2.5, 0), (4, 4, 1)),
                                     box((0, 1, 0), (1.5, 2.5, 1)), box((2.5, 1, 0), (4, 2.5, 1))])


def sheet() -> trimesh.Trimesh:
    """An open surface (no sides, no bottom): z = 1 + x / 4 over 0..4 x 0..2 in eight triangles."""
    xs, ys = np.arange(0, 5, 2.0), np.arange(0, 3, 1.0)
    gx, gy = np.meshgrid(xs, ys)
    v = np.stack([gx.ravel(), gy.ravel(), 1 + gx.ravel() / 4], axis=1)
    nx = len(xs)
    f = []
    for i in range(len(ys) - 1):
        for j in range(nx - 1):
            a, b, c, d = i * nx + j, i * nx + j + 1, (i + 1) * nx + j + 1, (i + 1) * nx + j
            f += [[a, b, c], [a, c, d]]
    return trimesh.Trimesh(v, np.array(f), process=False)


def write_3mf_inch(path, mesh: trimesh.Trimesh) -> None:
    """A minimal 3MF whose model unit is the inch (trimesh writes millimetres only)."""
    verts = "".join(f'<vertex x="{x:g}" y="{y:g}" z="{z:g}"/>' for x, y, z in mesh.vertices)
    tris = "".join(f'<triangle v1="{a}" v2="{b}" v3="{c}"/>' for a, b, c in mesh.faces)
    model = ('<?xml version="1.0" encoding="UTF-8"?>\n<model unit="inch" xml:lang="en-US" '
             'xmlns="http://schemas.microsoft.com/3dmanufacturing/core/2015/02"><resources><object id="1" '
             f'type="model"><mesh><vertices>{verts}</vertices><triangles>{tris}</triangles></mesh></object>'
             '</resources><build><item objectid="1"/></build></model>')
    types = ('<?xml version="1.0" encoding="UTF-8"?>\n<Types xmlns="http://schemas.openxmlformats.org/package/2006/'
             'content-types"><Default Extension="rels" ContentType="application/vnd.openxmlformats-package.'
             'relationships+xml"/><Default Extension="model" ContentType="application/vnd.ms-package.'
             '3dmanufacturing-3dmodel+xml"/></Types>')
    rels = ('<?xml version="1.0" encoding="UTF-8"?>\n<Relationships xmlns="http://schemas.openxmlformats.org/'
            'package/2006/relationships"><Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.'
            'microsoft.com/3dmanufacturing/2013/01/3dmodel"/></Relationships>')
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for name, text in (("[Content_Types].xml", types), ("_rels/.rels", rels), ("3D/3dmodel.model", model)):
            zf.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), text)


def main() -> None:
    os.makedirs(HERE, exist_ok=True)
    out = lambda name: os.path.join(HERE, name)  # noqa: E731
    with open(out("step.stl"), "wb") as fh:
        fh.write(step().export(file_type="stl"))
    with open(out("pyramid_ascii.stl"), "w") as fh:
        fh.write(pyramid().export(file_type="stl_ascii"))
    with open(out("mushroom.obj"), "w") as fh:
        fh.write(mushroom().export(file_type="obj", include_normals=False, include_texture=False, header=None))
    with open(out("frame.ply"), "wb") as fh:
        fh.write(frame().export(file_type="ply", encoding="ascii"))
    with open(out("sheet_open.off"), "w") as fh:
        fh.write(sheet().export(file_type="off"))
    write_3mf_inch(out("box_inch.3mf"), box((0, 0, 0), (1, 0.5, 0.25)))


if __name__ == "__main__":
    main()
