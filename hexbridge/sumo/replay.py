"""The replay files of a run folder: ``routes.rou.xml`` (every vehicle's realised
route, its holds as stops) and ``run.sumocfg``, with which ``sumo-gui -c run.sumocfg``
(or SUMO alone) replays the run."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path
from xml.sax.saxutils import quoteattr

from ..outputs import atomic_write_text
from .edges import (
    AIRCRAFT_VCLASS,
    HOLD,
    HOLD_VCLASS,
    VTYPE,
    VTYPE_ATTRIBUTES,
    VTYPE_HOLD,
    VTYPE_SPEED_DEV,
    VTYPE_SPEED_FACTOR,
    edge_kind,
)
from .netgen import STUB_M


def _vtype_attrs(speed_ms: float) -> str:
    vt = " ".join(f'{k}="{v:g}"' for k, v in VTYPE_ATTRIBUTES)
    return vt + (f' maxSpeed="{speed_ms:.4f}" speedFactor="{VTYPE_SPEED_FACTOR:g}" '
                 f'speedDev="{VTYPE_SPEED_DEV:g}"')


def write_routes(vehroute: Path, out: Path, speed_ms: float, end_s: float,
                 speeds: dict[str, float] | None = None) -> int:
    """``routes.rou.xml``: every vehicle's realised route and its executed holds as
    stops, read from SUMO's own vehroute output. It opens in sumo-gui and is what
    SUMO alone replays (the benchmark's bare replay). Returns the vehicle count.

    ``speeds`` (vehicle id -> m/s, a fleet of classes, SPEC section 10): each distinct
    speed gets its own pair of types (``VTYPE_<m/s>``, ``..._hold``); otherwise every
    vehicle flies at ``speed_ms``."""
    vt = _vtype_attrs(speed_ms)
    lines = ['<?xml version="1.0" encoding="UTF-8"?>', "<routes>"]
    type_of: dict[float, str] = {}
    if speeds:
        for v in sorted(set(speeds.values())):
            tid = type_of[v] = f"{VTYPE}_{v:.6f}"
            lines += [f'    <vType id="{tid}" vClass="{AIRCRAFT_VCLASS}" {_vtype_attrs(v)}/>',
                      f'    <vType id="{tid}_hold" vClass="{HOLD_VCLASS}" {_vtype_attrs(v)}/>']
    else:
        lines += [f'    <vType id="{VTYPE}" vClass="{AIRCRAFT_VCLASS}" {vt}/>',
                  f'    <vType id="{VTYPE_HOLD}" vClass="{HOLD_VCLASS}" {vt}/>']
    vehicles = []
    if vehroute.is_file():
        # ElementTree, one vehicle at a time: sumolib's parser builds classes per
        # element and took 2 s on a paper run's output
        for _ev, v in ET.iterparse(vehroute):
            if v.tag != "vehicle":
                continue
            routes = v.findall("route") or v.findall("routeDistribution/route")
            if not routes:
                v.clear()
                continue
            stops = []
            for st in v.findall("stop"):
                ended = float(st.get("ended") or -1)
                if ended >= 0:
                    stops.append((st.get("lane"), float(st.get("endPos")), ended))
                elif float(st.get("started") or -1) >= 0:
                    stops.append((st.get("lane"), float(st.get("endPos")), float(end_s)))
            vehicles.append((float(v.get("depart")), v.get("id"), routes[-1].get("edges"),
                             stops))
            v.clear()
    vehicles.sort()
    for depart, vid, edges, stops in vehicles:
        held = any(edge_kind(e) == HOLD for e in edges.split())
        if speeds:
            vtype = type_of[speeds[vid]] + ("_hold" if held else "")
        else:
            vtype = VTYPE_HOLD if held else VTYPE
        lines.append(f'    <vehicle id={quoteattr(vid)} type="{vtype}" depart="{depart:.2f}" '
                     f'departPos="{STUB_M:.2f}" departSpeed="max" arrivalPos="0">')
        lines.append(f"        <route edges={quoteattr(edges)}/>")
        for lane, end_pos, ended in stops:
            lines.append(f'        <stop lane="{lane}" endPos="{end_pos:.2f}" '
                         f'until="{ended:.2f}"/>')
        lines.append("    </vehicle>")
    lines.append("</routes>")
    atomic_write_text(out / "routes.rou.xml", "\n".join(lines) + "\n")
    return len(vehicles)


def write_sumocfg(out: Path, net_rel: str, step_s: float) -> None:
    text = f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- Opens this hexbridge run in sumo-gui: sumo-gui -c run.sumocfg -->
<configuration>
    <input>
        <net-file value="{net_rel}"/>
        <route-files value="routes.rou.xml"/>
    </input>
    <time>
        <step-length value="{step_s:g}"/>
    </time>
    <processing>
        <time-to-teleport value="-1"/>
        <collision.action value="none"/>
    </processing>
</configuration>
"""
    atomic_write_text(out / "run.sumocfg", text)
