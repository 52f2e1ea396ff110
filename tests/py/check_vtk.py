"""Independent check of `repro export vtk` output against the Parquet frames.

Usage: check_vtk.py RUN_DIR VTK_DIR
The particle .vtu files are read with meshio; the contact .vtp files (which
meshio does not read) with a few lines of XML + base64 decoding written here
from the VTK file-format specification, not from our writer. Prints one line
per check and exits non-zero on the first mismatch.
"""
import base64
import struct
import sys
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pyarrow.parquet as pq

run, out = sys.argv[1], sys.argv[2]

frames = pq.read_table(f"{run}/frames.parquet").to_pandas()
collection = ET.parse(f"{out}/particles.pvd").getroot().find("Collection")
steps = collection.findall("DataSet")
times = list(dict.fromkeys(frames.time))  # frame order as written
assert len(steps) == len(times), (len(steps), len(times))
for ds, t in zip(steps, times):
    assert float(ds.get("timestep")) == t, (ds.get("timestep"), t)
    m = meshio.read(f"{out}/{ds.get('file')}")
    f = frames[frames.time == t]
    assert np.array_equal(m.points, f[["x", "y", "z"]].to_numpy())
    assert np.array_equal(m.point_data["radius"], f.radius.to_numpy())
    assert np.array_equal(m.point_data["velocity"], f[["vx", "vy", "vz"]].to_numpy())
    assert np.array_equal(m.point_data["omega"], f[["wx", "wy", "wz"]].to_numpy())
    assert np.array_equal(m.point_data["species"], f.species.to_numpy())
    assert np.array_equal(m.point_data["tag"], f.tag.to_numpy())
    assert np.array_equal(m.point_data["id"], f.id.to_numpy())
    assert len(m.cells_dict["vertex"]) == len(f)
print(f"particles: {len(steps)} frames match frames.parquet")

TYPES = {"Float64": "<f8", "Int64": "<i8", "UInt64": "<u8", "UInt32": "<u4", "UInt8": "u1"}


def arrays(path):
    """Named arrays of an XML VTK file with inline base64 binary data."""
    root = ET.parse(path).getroot()
    assert root.get("byte_order") == "LittleEndian"
    header = "<Q" if root.get("header_type") == "UInt64" else "<I"
    size = struct.calcsize(header)
    named = {}
    for section in root.iter():
        for da in section.findall("DataArray"):
            assert da.get("format") == "binary", da.get("format")
            raw = base64.b64decode(da.text.strip())
            (n,) = struct.unpack(header, raw[:size])
            # the one array of <Points> goes by its section, whatever its name
            name = None if section.tag == "Points" else da.get("Name")
            named[(section.tag, name)] = np.frombuffer(
                raw[size : size + n], dtype=TYPES[da.get("type")]
            )
    return named


contacts = pq.read_table(f"{run}/contacts.parquet").to_pandas()
collection = ET.parse(f"{out}/contacts.pvd").getroot().find("Collection")
steps = collection.findall("DataSet")
times = list(dict.fromkeys(contacts.time))
assert len(steps) == len(times) and len(steps) > 0, (len(steps), len(times))
for ds, t in zip(steps, times):
    a = arrays(f"{out}/{ds.get('file')}")
    c = contacts[contacts.time == t]
    pts = a[("Points", None)].reshape(-1, 3)
    p = c[["px", "py", "pz"]].to_numpy()
    branch = c[["lx", "ly", "lz"]].to_numpy()
    assert np.allclose(pts[0::2], p - 0.5 * branch, rtol=0, atol=1e-15)
    assert np.allclose(pts[1::2], p + 0.5 * branch, rtol=0, atol=1e-15)
    assert np.array_equal(a[("Lines", "connectivity")], np.arange(2 * len(c)))
    assert np.array_equal(a[("CellData", "fn")], c["fn"].to_numpy())
    ft = np.sqrt(c.ftx**2 + c.fty**2 + c.ftz**2).to_numpy()
    assert np.allclose(a[("CellData", "ft")], ft, rtol=1e-15, atol=0)
    assert np.array_equal(a[("CellData", "overlap")], c.overlap.to_numpy())
    assert np.array_equal(a[("CellData", "wall")], c.wall.to_numpy())
    assert np.array_equal(a[("CellData", "sliding")].astype(bool), c.sliding.to_numpy())
print(f"contacts: {len(steps)} snapshots match contacts.parquet")

walls = meshio.read(f"{out}/walls.vtu")
print(f"walls: {sum(len(b.data) for b in walls.cells)} cells, walls {sorted(int(w) for w in set(np.concatenate(walls.cell_data['wall'])))}")
