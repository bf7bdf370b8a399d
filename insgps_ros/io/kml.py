"""KML of a trajectory for a map (Google Earth, QGIS, ...): the standard library's XML writer.

One folder with a line per run of the same ``solution`` mode (colour by mode, so coasting on the
INS or single-point stretches stand out), start and end placemarks. Points are thinned to at most
one per ``min_spacing_m`` of travel (a 64 Hz hour is 230 000 points; a map needs metres, not
centimetres); a mode change always starts a new line. Heights are ellipsoidal while KML's absolute
altitudes are above mean sea level, so lines are ``clampToGround`` (a mapping tool draws them on
the terrain, not metres off it). simplekml was not used: unmaintained since 2021, and the few
elements needed here are a page of ElementTree.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

from insgps_ros.io.atomic import atomic_binary_output

KML_NS = "http://www.opengis.net/kml/2.2"
# aabbggrr (KML colour order)
MODE_COLOURS = {"ins-dgps": "ff00b000", "dgps": "ff00b000", "ins-spp": "ff00a5ff", "spp": "ff00a5ff",
                "ins-gnss": "ffffaa00", "ins-free": "ff0000ff", "ins-align": "ffff00ff"}
OTHER_COLOUR = "ff888888"


def thin(lat_deg: npt.NDArray[np.float64], lon_deg: npt.NDArray[np.float64], min_spacing_m: float
         ) -> npt.NDArray[np.int64]:
    """Indices of the points kept: the first, then each at least ``min_spacing_m`` from the last kept."""
    keep = [0]
    r = 6_371_000.0
    last_lat, last_lon = lat_deg[0], lon_deg[0]
    cos_lat = math.cos(math.radians(float(lat_deg[0])))
    for i in range(1, len(lat_deg)):
        dn = math.radians(float(lat_deg[i] - last_lat)) * r
        de = math.radians(float(lon_deg[i] - last_lon)) * r * cos_lat
        if dn * dn + de * de >= min_spacing_m * min_spacing_m:
            keep.append(i)
            last_lat, last_lon = lat_deg[i], lon_deg[i]
    if keep[-1] != len(lat_deg) - 1:
        keep.append(len(lat_deg) - 1)
    return np.array(keep, dtype=np.int64)


def write_kml(path: Path, name: str, lat_deg: npt.NDArray[np.float64], lon_deg: npt.NDArray[np.float64],
              modes: Sequence[str], description: str = "", min_spacing_m: float = 1.0) -> int:
    """Write the trajectory; returns the number of points written. Non-finite rows are skipped."""
    ok = np.isfinite(lat_deg) & np.isfinite(lon_deg)
    idx_ok = np.flatnonzero(ok)
    ET.register_namespace("", KML_NS)

    def el(parent: ET.Element, tag: str, text: str | None = None) -> ET.Element:
        e = ET.SubElement(parent, f"{{{KML_NS}}}{tag}")
        if text is not None:
            e.text = text
        return e

    root = ET.Element(f"{{{KML_NS}}}kml")
    doc = el(root, "Document")
    el(doc, "name", name)
    if description:
        el(doc, "description", description)
    used = sorted({modes[int(i)] for i in idx_ok})
    for mode in used:
        style = el(doc, "Style")
        style.set("id", f"mode-{mode or 'none'}")
        line = el(style, "LineStyle")
        el(line, "color", MODE_COLOURS.get(mode, OTHER_COLOUR))
        el(line, "width", "3")
    points = 0
    if len(idx_ok):
        lat, lon = lat_deg[idx_ok], lon_deg[idx_ok]
        mode_ok = [modes[int(i)] for i in idx_ok]
        # runs of one mode, each thinned on its own (a run's last point is the next run's first)
        starts = [0] + [i for i in range(1, len(mode_ok)) if mode_ok[i] != mode_ok[i - 1]]
        for k, s in enumerate(starts):
            e = starts[k + 1] if k + 1 < len(starts) else len(mode_ok)
            stop = min(e + 1, len(mode_ok))
            sel = s + thin(lat[s:stop], lon[s:stop], min_spacing_m)
            pm = el(doc, "Placemark")
            el(pm, "name", f"{mode_ok[s] or 'trajectory'}")
            el(pm, "styleUrl", f"#mode-{mode_ok[s] or 'none'}")
            ls = el(pm, "LineString")
            el(ls, "tessellate", "1")
            el(ls, "altitudeMode", "clampToGround")
            el(ls, "coordinates", " ".join(f"{lon[j]:.8f},{lat[j]:.8f}" for j in sel))
            points += len(sel)
        for label, j in (("start", 0), ("end", len(lat) - 1)):
            pm = el(doc, "Placemark")
            el(pm, "name", label)
            pt = el(pm, "Point")
            el(pt, "coordinates", f"{lon[j]:.8f},{lat[j]:.8f}")
    tree = ET.ElementTree(root)
    ET.indent(tree)
    with atomic_binary_output(path) as fh:
        tree.write(fh, encoding="utf-8", xml_declaration=True)
    return points
