"""XDMF sidecar so ParaView opens the snapshots of a run file as a time series of point clouds."""
from __future__ import annotations

import os
from xml.sax.saxutils import quoteattr

import h5py

_TYPES = {"f": ("Float", 8), "i": ("Int", None), "u": ("UInt", None)}


def write_xdmf(h5_path, xdmf_path=None):
    xdmf_path = xdmf_path or os.path.splitext(h5_path)[0] + ".xdmf"
    ref = os.path.basename(h5_path)
    grids = []
    with h5py.File(h5_path, "r") as f:
        for name in sorted(f.get("snapshots", {})):
            g = f["snapshots"][name]
            if "x" not in g:
                continue
            n = g["x"].shape[0]
            t = float(g.attrs["t"])
            attrs = []
            for k in g:
                if k in ("x", "y"):
                    continue
                d = g[k]
                kind, prec = _TYPES.get(d.dtype.kind, ("Float", 8))
                prec = prec or d.dtype.itemsize
                attrs.append(
                    f'      <Attribute Name={quoteattr(k)} AttributeType="Scalar" Center="Node">\n'
                    f'        <DataItem Dimensions="{n}" NumberType="{kind}" Precision="{prec}" '
                    f'Format="HDF">{ref}:/snapshots/{name}/{k}</DataItem>\n      </Attribute>')
            grids.append(
                f'    <Grid Name="snap{name}" GridType="Uniform">\n'
                f'      <Time Value="{t!r}"/>\n'
                f'      <Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>\n'
                f'      <Geometry GeometryType="X_Y">\n'
                f'        <DataItem Dimensions="{n}" NumberType="Float" Precision="8" Format="HDF">'
                f'{ref}:/snapshots/{name}/x</DataItem>\n'
                f'        <DataItem Dimensions="{n}" NumberType="Float" Precision="8" Format="HDF">'
                f'{ref}:/snapshots/{name}/y</DataItem>\n'
                f'      </Geometry>\n' + "\n".join(attrs) + "\n    </Grid>")
    body = "\n".join(grids)
    text = ('<?xml version="1.0" ?>\n<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>\n'
            '<Xdmf Version="3.0">\n  <Domain>\n'
            '   <Grid Name="particles" GridType="Collection" CollectionType="Temporal">\n'
            f"{body}\n   </Grid>\n  </Domain>\n</Xdmf>\n")
    tmp = xdmf_path + ".tmp"
    with open(tmp, "w") as fh:
        fh.write(text)
    os.replace(tmp, xdmf_path)
    return xdmf_path
