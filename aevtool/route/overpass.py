"""OpenStreetMap road geometry from the Overpass API, assembled into one ordered polyline.

Member ways of a route relation come reversed, split, duplicated (forward/backward roles) and with
gaps; a graph over all fetched ways' points, with a shortest path (geodesic lengths) between the
points nearest to the start and the end, handles all of these. Each edge keeps its way's tags.
"""
from __future__ import annotations

import heapq
import json
from dataclasses import dataclass, field

import numpy as np

from .geo import geodesic_m

DEFAULT_OVERPASS_URL = "https://overpass-api.de/api/interpreter"
ATTRIBUTION = "(c) OpenStreetMap contributors, ODbL 1.0 (https://www.openstreetmap.org/copyright)"


class OverpassError(RuntimeError):
    """Overpass answered with an error (a `remark` in an HTTP 200 answer) or an unusable answer."""


class RouteGapError(ValueError):
    """No chain of fetched ways connects the start to the end."""


def query_relations(selectors: list[dict]) -> str:
    """Ways (with tags and geometry) of route relations, each selected by id or by network + ref."""
    parts = []
    for s in selectors:
        if "relation" in s:
            parts.append(f"rel({int(s['relation'])});")
        else:
            parts.append(f'rel["type"="route"]["route"="road"]["network"="{s["network"]}"]["ref"="{s["ref"]}"];')
    body = "".join(f"({p}way(r););" for p in parts)
    return f"[out:json][timeout:120];({body});out tags geom;"


def query_ways(way_ids: list[int]) -> str:
    return f"[out:json][timeout:120];way(id:{','.join(str(int(w)) for w in way_ids)});out tags geom;"


def validate_answer(text: str) -> None:
    """Raise ValueError for a truncated / malformed body (the fetcher retries those)."""
    data = json.loads(text)
    if not isinstance(data, dict) or "elements" not in data:
        raise ValueError("no 'elements' in the Overpass answer")


def parse_ways(text: str) -> list[dict]:
    """Ways with geometry from an `out tags geom` answer; a `remark` error is raised."""
    data = json.loads(text)
    remark = data.get("remark")
    if remark and ("error" in remark.lower() or not data.get("elements")):
        raise OverpassError(f"Overpass reported: {remark}")
    ways = []
    for e in data["elements"]:
        if e.get("type") == "way" and e.get("geometry"):
            ways.append({"id": e["id"], "tags": e.get("tags", {}),
                         "geometry": [(g["lat"], g["lon"]) for g in e["geometry"] if g is not None]})
        elif e.get("type") == "relation":
            for m in e.get("members", []):
                if m.get("type") == "way" and m.get("geometry"):
                    ways.append({"id": m["ref"], "tags": {}, "role": m.get("role", ""),
                                 "geometry": [(g["lat"], g["lon"]) for g in m["geometry"] if g is not None]})
    if not ways:
        raise OverpassError("the Overpass answer holds no ways with geometry (wrong selector?)")
    return ways


@dataclass
class Polyline:
    lat: np.ndarray
    lon: np.ndarray
    tags: list[dict]            # tags of the way each segment i -> i+1 belongs to
    way_ids: list[int] = field(default_factory=list)


def _key(p: tuple[float, float]) -> tuple[int, int]:
    return (round(p[0] * 1e7), round(p[1] * 1e7))


def _largest_component(adj: dict) -> set:
    seen: set = set()
    best: set = set()
    for root in adj:
        if root in seen:
            continue
        comp, stack = {root}, [root]
        while stack:
            for nk, _, _ in adj[stack.pop()]:
                if nk not in comp:
                    comp.add(nk)
                    stack.append(nk)
        seen |= comp
        if len(comp) > len(best):
            best = comp
    return best


def assemble(ways: list[dict], start: tuple[float, float] | None = None,
             end: tuple[float, float] | None = None) -> Polyline:
    """One ordered polyline from the start (or an end of the network) to the end."""
    coords: dict[tuple[int, int], tuple[float, float]] = {}
    adj: dict[tuple[int, int], list[tuple[tuple[int, int], float, int]]] = {}
    for wi, w in enumerate(ways):
        pts = w["geometry"]
        for a, b in zip(pts[:-1], pts[1:]):
            ka, kb = _key(a), _key(b)
            if ka == kb:
                continue
            coords[ka], coords[kb] = a, b
            d = geodesic_m(a[0], a[1], b[0], b[1])
            adj.setdefault(ka, []).append((kb, d, wi))
            adj.setdefault(kb, []).append((ka, d, wi))
    if len(coords) < 2:
        raise RouteGapError("the fetched ways hold fewer than two distinct points")
    keys = list(coords)
    arr = np.array([coords[k] for k in keys])

    def nearest(p):
        return keys[int(np.argmin((arr[:, 0] - p[0]) ** 2 + ((arr[:, 1] - p[1]) * np.cos(np.radians(p[0]))) ** 2))]

    if start is None or end is None:
        # ends of the network: the two dead ends (degree 1) farthest apart in its largest connected piece
        piece = _largest_component(adj)
        ends = [k for k in keys if len(adj[k]) == 1 and k in piece] or [k for k in keys if k in piece]
        e = np.array([coords[k] for k in ends])
        i, j = np.unravel_index(np.argmax(((e[:, None, :] - e[None, :, :]) ** 2).sum(-1)), (len(ends), len(ends)))
        s_key, e_key = (nearest(start) if start else ends[i]), (nearest(end) if end else ends[j])
    else:
        s_key, e_key = nearest(start), nearest(end)
    dist = {s_key: 0.0}
    prev: dict = {}
    heap = [(0.0, s_key)]
    while heap:
        d, k = heapq.heappop(heap)
        if k == e_key:
            break
        if d > dist.get(k, np.inf):
            continue
        for nk, w, wi in adj[k]:
            nd = d + w
            if nd < dist.get(nk, np.inf):
                dist[nk], prev[nk] = nd, (k, wi)
                heapq.heappush(heap, (nd, nk))
    if e_key not in dist:
        raise RouteGapError(
            f"no chain of fetched ways joins the start {coords[s_key]} to the end {coords[e_key]}: the route has "
            "a gap that no fetched way closes (add the missing relation or ways, or move the end points)")
    path, wids = [e_key], []
    while path[-1] != s_key:
        k, wi = prev[path[-1]]
        path.append(k)
        wids.append(wi)
    path.reverse()
    wids.reverse()
    lat = np.array([coords[k][0] for k in path])
    lon = np.array([coords[k][1] for k in path])
    return Polyline(lat, lon, [ways[w]["tags"] for w in wids], [ways[w]["id"] for w in wids])
