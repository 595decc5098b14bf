"""Reliability: every fault of the route pipeline's services, the route store under concurrent writers
and interrupts, silent wrong routes, and one-line errors (exit 2 for bad input, 1 for the world, 130
for Ctrl-C) with nothing on disk lost. Servers run on 127.0.0.1 only; slow cases use short deadlines."""
import http.server
import json
import os
import re
import socketserver
import stat
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from werkzeug import Response

from aevtool import cli
from aevtool.route import store
from aevtool.route.elevation import OpenTopoDataProvider, OpenTopographyProvider
from aevtool.route.geo import cumulative_m
from aevtool.route.http import Fetcher, FetchError, Refused
from aevtool.route.overpass import RouteGapError, assemble, validate_answer
from aevtool.route.profile import Profile, build_profile
from aevtool.route.store import RouteError, read_route, write_route

DATA = Path(__file__).parent / "data"
SECRET = "SECRETKEY0123456789"


def fetcher(tmp_path, **kw):
    return Fetcher(cache_dir=tmp_path / "cache", backoff_s=0.01, timeout_s=(0.5, 0.5), **kw)


def one_line_error(capsys) -> str:
    err = capsys.readouterr().err.strip()
    assert err.startswith("aevtool: error: ") and "\n" not in err and "Traceback" not in err, err
    return err


def cache_text(tmp_path) -> str:
    return "".join(p.read_text() for p in (tmp_path / "cache").rglob("*.json"))


ELEMENTS = json.dumps({"version": 0.6, "elements": [{"type": "way", "id": 1, "tags": {},
                                                     "geometry": [{"lat": 44.0, "lon": -73.0}, {"lat": 44.01, "lon": -73.0}]}]})


# ---- 1. nothing bad is cached; --refresh ---------------------------------------------------------------------
def test_a_transient_overpass_remark_is_retried_and_never_cached(httpserver, tmp_path):
    remark = (DATA / "overpass" / "remark-runtime-error-01.json").read_text()
    httpserver.expect_ordered_request("/i").respond_with_data(remark)
    httpserver.expect_ordered_request("/i").respond_with_data(ELEMENTS)
    f = fetcher(tmp_path)
    assert f.get(httpserver.url_for("/i"), data="q", validate=validate_answer) == ELEMENTS
    assert "runtime error" not in cache_text(tmp_path)
    httpserver.clear()
    httpserver.expect_request("/j").respond_with_data(remark)
    with pytest.raises(FetchError, match="Query timed out"):
        fetcher(tmp_path, retries=1).get(httpserver.url_for("/j"), data="q", validate=validate_answer)
    assert "runtime error" not in cache_text(tmp_path)


def test_an_overpass_answer_without_elements_is_refused_at_once_and_not_cached(httpserver, tmp_path):
    httpserver.expect_request("/i").respond_with_data('{"version": 0.6, "elements": []}')
    with pytest.raises(Refused, match="no elements"):
        fetcher(tmp_path).get(httpserver.url_for("/i"), data="q", validate=validate_answer)
    assert len(httpserver.log) == 1 and cache_text(tmp_path) == ""


def test_opentopodata_with_too_few_results_is_retried_not_cached(httpserver, tmp_path):
    httpserver.expect_ordered_request("/v1/srtm30m").respond_with_json({"status": "OK", "results": [{"elevation": 1.0}]})
    httpserver.expect_ordered_request("/v1/srtm30m").respond_with_json(
        {"status": "OK", "results": [{"elevation": 1.0}, {"elevation": 2.0}]})
    p = OpenTopoDataProvider(fetcher(tmp_path), httpserver.url_for("/v1/srtm30m"), 0.0)
    z, _ = p.elevations([44.0, 44.001], [-73.0, -73.0])
    assert z.tolist() == [1.0, 2.0] and len(httpserver.log) == 2
    entries = [json.loads(json.loads(e.read_text())["body"]) for e in (tmp_path / "cache").rglob("*.json")]
    assert [len(e["results"]) for e in entries] == [2]  # only the complete answer


def test_opentopodata_invalid_request_is_not_retried(httpserver, tmp_path):
    httpserver.expect_request("/v1/srtm30m").respond_with_json({"status": "INVALID_REQUEST", "error": "Invalid locations"},
                                                               status=200)
    p = OpenTopoDataProvider(fetcher(tmp_path), httpserver.url_for("/v1/srtm30m"), 0.0)
    with pytest.raises(Refused, match="INVALID_REQUEST"):
        p.elevations([44.0], [-73.0])
    assert len(httpserver.log) == 1


def test_refresh_fetches_again_and_replaces_the_entry(httpserver, tmp_path):
    httpserver.expect_ordered_request("/x").respond_with_data('{"elements": [1]}')
    httpserver.expect_ordered_request("/x").respond_with_data('{"elements": [2]}')
    url = httpserver.url_for("/x")
    assert fetcher(tmp_path).get(url) == '{"elements": [1]}'
    assert fetcher(tmp_path).get(url) == '{"elements": [1]}'
    assert fetcher(tmp_path, refresh=True).get(url) == '{"elements": [2]}'
    assert fetcher(tmp_path).get(url) == '{"elements": [2]}'
    assert len(httpserver.log) == 2


# ---- 2. API keys never leak ----------------------------------------------------------------------------
def test_the_api_key_reaches_no_cache_file_log_or_error(httpserver, tmp_path):
    grid = "ncols 3\nnrows 3\nxllcorner -73.02\nyllcorner 43.98\ncellsize 0.02\nNODATA_value -9999\n" + "100 100 100\n" * 3
    httpserver.expect_request("/g").respond_with_data(grid)
    logs = []
    f = fetcher(tmp_path, log=logs.append)
    z, info = OpenTopographyProvider(f, SECRET, "SRTMGL3", httpserver.url_for("/g")).elevations([44.0], [-73.0])
    assert z[0] == pytest.approx(100.0)
    assert httpserver.log[0][0].args["API_Key"] == SECRET  # sent ...
    assert SECRET not in cache_text(tmp_path) and SECRET not in json.dumps(info) and SECRET not in " ".join(logs)
    # ... and a new key finds the same cached answer
    OpenTopographyProvider(f, "OTHERKEY", "SRTMGL3", httpserver.url_for("/g")).elevations([44.0], [-73.0])
    assert len(httpserver.log) == 1
    with pytest.raises(FetchError) as exc:  # a refused connection: the URL in the error is redacted
        OpenTopographyProvider(fetcher(tmp_path / "b", retries=1, log=logs.append), SECRET, "SRTMGL3",
                               "http://127.0.0.1:9/g").elevations([45.0], [-73.0])
    assert SECRET not in str(exc.value) and SECRET not in " ".join(logs)


# ---- 3. deadlines --------------------------------------------------------------------------------------
class _Server:
    """A threaded HTTP server on 127.0.0.1 whose handler misbehaves on purpose; bounded and short-lived."""

    def __init__(self, handler):
        class H(http.server.BaseHTTPRequestHandler):
            def do_GET(self):
                handler(self)

            def log_message(self, *a):
                pass

        self.srv = socketserver.ThreadingTCPServer(("127.0.0.1", 0), H)
        self.srv.daemon_threads = True
        self.thread = threading.Thread(target=self.srv.serve_forever, daemon=True)

    def __enter__(self):
        self.thread.start()
        return f"http://127.0.0.1:{self.srv.server_address[1]}/x"

    def __exit__(self, *a):
        self.srv.shutdown()
        self.srv.server_close()


def drip(h):
    h.send_response(200)
    h.send_header("Content-Length", "1000")
    h.end_headers()
    for _ in range(40):  # at most 4 s of one byte per 0.1 s
        try:
            h.wfile.write(b" ")
            h.wfile.flush()
        except OSError:
            return
        time.sleep(0.1)


def test_a_body_dripped_a_byte_at_a_time_ends_at_the_deadline(tmp_path):
    with _Server(drip) as url:
        t0 = time.monotonic()
        with pytest.raises(FetchError, match="deadline"):
            Fetcher(cache_dir=tmp_path, deadline_s=0.8, backoff_s=0.01).get(url)
        assert time.monotonic() - t0 < 3.0


def test_slow_failures_end_at_the_deadline_not_after_all_retries(tmp_path):
    def slow_503(h):
        time.sleep(0.3)
        h.send_response(503)
        h.send_header("Content-Length", "0")
        h.end_headers()

    with _Server(slow_503) as url:
        t0 = time.monotonic()
        with pytest.raises(FetchError):
            Fetcher(cache_dir=tmp_path, deadline_s=1.0, retries=50, backoff_s=0.2, max_wait_s=0.5).get(url)
        assert time.monotonic() - t0 < 3.0


def test_retry_after_past_the_deadline_fails_at_once(httpserver, tmp_path):
    httpserver.expect_request("/x").respond_with_response(Response("later", 429, {"Retry-After": "3600"}))
    t0 = time.monotonic()
    with pytest.raises(FetchError, match="retry in 3600 s, past the deadline"):
        fetcher(tmp_path, deadline_s=5.0).get(httpserver.url_for("/x"))
    assert time.monotonic() - t0 < 2.0


class _RawServer:
    """A TCP server on 127.0.0.1 that answers each connection with `behaviour(socket, n)` (n: the
    connection's number), for faults below HTTP: headers dripped, a reset or a short body mid-answer."""

    def __init__(self, behaviour):
        import socket

        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(8)
        self.behaviour, self.count = behaviour, 0

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.count += 1
            threading.Thread(target=self._one, args=(conn, self.count), daemon=True).start()

    def _one(self, conn, n):
        try:
            conn.recv(65536)
            self.behaviour(conn, n)
        except OSError:
            pass
        finally:
            conn.close()

    def __enter__(self):
        threading.Thread(target=self._serve, daemon=True).start()
        return f"http://127.0.0.1:{self.sock.getsockname()[1]}/x"

    def __exit__(self, *a):
        self.sock.close()


GOOD = b"HTTP/1.1 200 OK\r\nContent-Length: 2\r\nConnection: close\r\n\r\nok"


def test_headers_dripped_a_byte_at_a_time_end_at_the_deadline(tmp_path):
    def drip_headers(conn, n):
        for b in b"HTTP/1.1 200 OK\r\nX-Slow: " + b"a" * 200:
            conn.send(bytes([b]))
            time.sleep(0.2)

    with _RawServer(drip_headers) as url:
        t0 = time.monotonic()
        with pytest.raises(FetchError, match=r"no usable answer within the 1 s deadline"):
            Fetcher(cache_dir=tmp_path, deadline_s=1.0, timeout_s=(0.5, 0.5), backoff_s=0.01).get(url)
        assert time.monotonic() - t0 < 2.5


def _reset(conn):
    import socket
    import struct

    conn.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))  # close sends RST


@pytest.mark.parametrize("fault, match", [
    ("reset", "Connection reset"),
    ("short", r"IncompleteRead\(10 bytes read, 90 more expected\)"),
    ("gzip", "a broken gzip body"),
])
def test_a_body_broken_midway_is_retried_then_one_line(tmp_path, fault, match):
    import gzip

    def broken(conn, n):
        if fault == "gzip":
            body = gzip.compress(b"hello" * 100)[:30] + b"garbage"
            conn.send(b"HTTP/1.1 200 OK\r\nContent-Encoding: gzip\r\nContent-Length: %d\r\n\r\n" % len(body) + body)
        else:
            conn.send(b"HTTP/1.1 200 OK\r\nContent-Length: 100\r\n\r\n" + b"x" * 10)
            if fault == "reset":
                _reset(conn)

    with _RawServer(lambda conn, n: broken(conn, n) if n < 3 else conn.send(GOOD)) as url:
        assert fetcher(tmp_path).get(url) == "ok"          # retried until whole
    with _RawServer(broken) as url:
        with pytest.raises(FetchError, match=match) as exc:
            fetcher(tmp_path, retries=2).get(url)
    assert "\n" not in str(exc.value) and "Traceback" not in str(exc.value)
    assert cache_text(tmp_path).count('"body"') == 1      # only the whole answer was kept


def test_a_key_in_the_url_or_echoed_in_an_error_body_is_never_stored_or_shown(httpserver, tmp_path):
    from aevtool.route.http import redact

    httpserver.expect_request("/ok").respond_with_data('{"elements": [1]}')
    httpserver.expect_request("/bad").respond_with_json({"error": f"invalid key {SECRET} for this dataset"},
                                                        status=403)
    logs = []
    f = fetcher(tmp_path, log=logs.append)
    base = httpserver.url_for("/ok")
    user = base.replace("http://", f"http://robot:{SECRET}x@")
    for url in (f"{base}?apikey={SECRET}&dataset=srtm", f"{base}?access_token={SECRET}",
                f"{base}?Token={SECRET}", user):
        assert f.get(url) == '{"elements": [1]}'
    with pytest.raises(Refused) as exc:
        f.get(httpserver.url_for("/bad"), params={"api_key": SECRET})
    shown = " ".join(logs) + str(exc.value) + cache_text(tmp_path)
    assert SECRET not in shown and "HTTP 403" in str(exc.value)
    assert httpserver.log[0][0].args["apikey"] == SECRET            # sent all the same
    assert SECRET not in redact(f'{{"token": "{SECRET}", "url": "https://u:{SECRET}@h/x?key={SECRET}"}}')


def test_only_answers_the_pipeline_can_use_are_cached(httpserver, tmp_path):
    """Overpass answers without ways or with broken coordinates, elevation answers all null or absurd:
    refused or retried, never cached, so a later run against a good server succeeds."""
    no_ways = json.dumps({"version": 0.6, "elements": [{"type": "node", "id": 1, "lat": 44.0, "lon": -73.0}]})
    bad_coords = ELEMENTS.replace('"lat": 44.01', '"lat": 144.01')
    httpserver.expect_ordered_request("/o").respond_with_data(no_ways)
    with pytest.raises(Refused, match="no ways with geometry"):
        fetcher(tmp_path).get(httpserver.url_for("/o"), data="q", validate=validate_answer)
    httpserver.expect_ordered_request("/o").respond_with_data(bad_coords)
    httpserver.expect_ordered_request("/o").respond_with_data(ELEMENTS)
    assert fetcher(tmp_path).get(httpserver.url_for("/o"), data="q", validate=validate_answer) == ELEMENTS
    for bad in ([{"elevation": None}, {"elevation": None}], [{"elevation": 1e9}, {"elevation": 300.0}],
                [{"elevation": float("nan")}, {"elevation": float("nan")}]):
        httpserver.expect_ordered_request("/v1/srtm30m").respond_with_data(json.dumps({"status": "OK", "results": bad}))
    httpserver.expect_ordered_request("/v1/srtm30m").respond_with_json(
        {"status": "OK", "results": [{"elevation": 301.0}, {"elevation": 302.0}]})
    p = OpenTopoDataProvider(fetcher(tmp_path), httpserver.url_for("/v1/srtm30m"), 0.0)
    assert p.elevations([44.0, 44.001], [-73.0, -73.0])[0].tolist() == [301.0, 302.0]
    bodies = [json.loads(json.loads(e.read_text())["body"]) for e in (tmp_path / "cache").rglob("*.json")]
    assert sorted(map(json.dumps, bodies)) == sorted(map(json.dumps, [json.loads(ELEMENTS), {
        "status": "OK", "results": [{"elevation": 301.0}, {"elevation": 302.0}]}]))
    grid = "ncols 2\nnrows 2\nxllcorner -73.02\nyllcorner 43.98\ncellsize 0.02\nNODATA_value -9999\n"
    with pytest.raises(ValueError, match="outside the -500 to 9000 m"):
        OpenTopographyProvider.validate_grid(grid + "100 100\n100 99999\n")


def test_a_cached_entry_that_fails_todays_checks_is_fetched_again(httpserver, tmp_path):
    from aevtool.route.http import request_key

    url = httpserver.url_for("/o")
    f = fetcher(tmp_path)
    no_ways = json.dumps({"version": 0.6, "elements": [{"type": "node", "id": 1, "lat": 44.0, "lon": -73.0}]})
    f._write_cache(request_key("POST", url, None, "q"), url, None, no_ways)   # as an older, laxer version kept it
    httpserver.expect_request("/o").respond_with_data(ELEMENTS)
    logs = []
    assert fetcher(tmp_path, log=logs.append).get(url, data="q", validate=validate_answer) == ELEMENTS
    assert any("fails today's checks" in m for m in logs) and len(httpserver.log) == 1


def test_a_relation_runs_in_its_member_order_and_the_route_says_so():
    """Without --start/--end the route starts at an ordered relation's first member, whichever way its
    ways are drawn; an unordered relation (the real A 555 answer) runs between the farthest ends; the
    polyline says which rule chose the direction."""
    from aevtool.route.overpass import parse_ways

    pts = [(44.10 + i * 0.002, -73.70 - 0.001 * i) for i in range(41)]
    members = [{"id": 100 + k, "tags": {}, "relation": 1, "member_index": k,
                "geometry": pts[i:i + 6][::-1] if k % 2 else pts[i:i + 6]} for k, i in enumerate(range(0, 40, 5))]
    for order in (members, [{**w, "member_index": len(members) - w["member_index"]} for w in members]):
        line = assemble(order)
        first = min(order, key=lambda w: w["member_index"])["geometry"]
        assert (round(line.lat[0], 6), round(line.lon[0], 6)) in {(round(a, 6), round(b, 6)) for a, b in first}
        assert "member order" in line.direction
    real = assemble(parse_ways((DATA / "overpass" / "relation-04.json").read_text()))
    assert "farthest ends" in real.direction and "no ordered relation" in real.direction


# ---- 4. redirect loop ------------------------------------------------------------------------------------
def test_a_redirect_loop_is_one_clear_error(httpserver, tmp_path):
    httpserver.expect_request("/a").respond_with_response(Response("", 302, {"Location": httpserver.url_for("/b")}))
    httpserver.expect_request("/b").respond_with_response(Response("", 302, {"Location": httpserver.url_for("/a")}))
    with pytest.raises(FetchError, match="redirects in a loop"):
        fetcher(tmp_path).get(httpserver.url_for("/a"))


# ---- 6. the route store --------------------------------------------------------------------------------
def profile(n=30, offset=0.0):
    s = np.arange(n) * 10.0
    lat, lon = 44.0 + s / 111_000.0, np.full(n, -73.0)
    z = 100.0 + offset + 0.01 * s
    return Profile(s, lat, lon, z, np.gradient(z, s), np.full(n, 20.0), z, {"spacing_m": 10.0})


def test_two_writers_and_a_reader_of_one_name_always_see_a_whole_route(tmp_path):
    errors, stop = [], threading.Event()

    def writer(k):
        for i in range(8):
            write_route(tmp_path, "r", profile(20 + 3 * i + k, offset=100.0 * k), {"source": f"writer {k}"})

    def reader():
        while not stop.is_set():
            try:
                df, meta = read_route(tmp_path, "r")
                assert len(df) == meta["statistics"]["points"]
            except FileNotFoundError:
                pass  # before the first write
            except Exception as exc:  # noqa: BLE001
                errors.append(repr(exc))

    threads = [threading.Thread(target=writer, args=(k,)) for k in range(2)] + [threading.Thread(target=reader)]
    for t in threads:
        t.start()
    for t in threads[:2]:
        t.join()
    stop.set()
    threads[2].join()
    assert errors == []
    df, meta = read_route(tmp_path, "r")
    assert len(list(tmp_path.glob("r*.csv"))) == 1 and meta["csv_file"] == next(tmp_path.glob("r*.csv")).name


def test_an_interrupted_write_leaves_the_previous_route(tmp_path, monkeypatch):
    write_route(tmp_path, "r", profile(30), {"source": "first"})
    real = store.atomic_write_text

    def interrupted(path, text):
        if path.suffix == ".json":
            raise KeyboardInterrupt
        real(path, text)

    monkeypatch.setattr(store, "atomic_write_text", interrupted)
    with pytest.raises(KeyboardInterrupt):
        write_route(tmp_path, "r", profile(50), {"source": "second"})
    monkeypatch.undo()
    df, meta = read_route(tmp_path, "r")
    assert meta["source"] == "first" and len(df) == 30


# ---- 7, 8. names and options ----------------------------------------------------------------------------
@pytest.mark.parametrize("name", ["../elsewhere/foo", "/etc/passwd", "a/b", "..", "UPPER"])
def test_a_route_name_never_leaves_the_routes_folder(name, capsys):
    assert cli.main(["route", "show", name]) == 2
    assert "route name" in one_line_error(capsys)


def test_routes_dir_is_accepted_after_the_subcommand(tmp_path, capsys):
    write_route(tmp_path, "r", profile(), {"source": "t"})
    assert cli.main(["route", "list", "--routes-dir", str(tmp_path)]) == 0
    assert cli.main(["route", "show", "r", "--routes-dir", str(tmp_path), "--out", str(tmp_path / "r.png")]) == 0
    assert cli.build_parser().parse_args(["route", "fetch", "x", "--routes-dir", "D"]).routes_dir == "D"
    assert cli.build_parser().parse_args(["route", "--routes-dir", "E", "fetch", "x"]).routes_dir == "E"


@pytest.mark.parametrize("damage, reason", [
    (lambda j, c: j.write_text("[1, 2]"), "holds a list"),
    (lambda j, c: j.write_text(json.dumps({**json.loads(j.read_text()), "statistics": None})), "no statistics"),
    (lambda j, c: j.write_text(j.read_text()[:40]), "not valid JSON"),
    (lambda j, c: c.write_text("distance_m,lat\n0,44\n"), "checksum"),
])
def test_a_damaged_route_is_listed_as_unreadable_and_refused(tmp_path, capsys, damage, reason):
    csv_path, json_path = write_route(tmp_path, "r", profile(), {"source": "t"})
    damage(json_path, csv_path)
    assert cli.main(["route", "--routes-dir", str(tmp_path), "list"]) == 0
    out = capsys.readouterr().out
    if reason != "checksum":
        assert "unreadable" in out and reason in out
    assert cli.main(["route", "--routes-dir", str(tmp_path), "show", "r"]) == 2
    assert reason in one_line_error(capsys)


def test_a_route_csv_with_wrong_columns_or_only_a_header_is_refused(tmp_path):
    import hashlib

    for text, match in (("a,b\n1,2\n3,4\n", "lacks column"), (",".join(store.COLUMNS) + "\n", "holds 0 point")):
        (tmp_path / "r.csv").write_text(text)
        (tmp_path / "r.json").write_text(json.dumps({"statistics": {"length_m": 1.0},
                                                     "csv_sha256": hashlib.sha256(text.encode()).hexdigest()}))
        with pytest.raises(RouteError, match=match):
            read_route(tmp_path, "r")


# ---- 9-14. silent wrong routes -------------------------------------------------------------------------
def track(n=200, step_deg=2e-4):
    return [(44.1 + i * step_deg, -71.6 + 0.5 * i * step_deg) for i in range(n)]


def gpx_file(path, pts, ele=None):
    body = "".join(f'<trkpt lat="{a}" lon="{b}"><ele>{ele[i] if ele is not None else 500}</ele></trkpt>'
                   for i, (a, b) in enumerate(pts))
    path.write_text(f'<?xml version="1.0"?><gpx version="1.1" xmlns="http://www.topografix.com/GPX/1/1">'
                    f"<trk><trkseg>{body}</trkseg></trk></gpx>")
    return path


def test_shuffled_points_are_refused(tmp_path, capsys):
    pts = track()
    rng = np.random.default_rng(3)
    shuffled = [pts[i] for i in rng.permutation(len(pts))]
    assert cli.main(["route", "--routes-dir", str(tmp_path / "r"), "import", "t", str(gpx_file(tmp_path / "s.gpx", shuffled))]) == 2
    assert "out of order" in one_line_error(capsys)
    assert cli.main(["route", "--routes-dir", str(tmp_path / "r"), "import", "t", str(gpx_file(tmp_path / "o.gpx", pts))]) == 0


def test_impossible_elevations_and_grades_are_refused(tmp_path, capsys):
    pts = track(60)
    ele = [500.0] * 60
    ele[30] = 1e12
    assert cli.main(["route", "--routes-dir", str(tmp_path), "import", "t", str(gpx_file(tmp_path / "a.gpx", pts, ele))]) == 2
    assert re.search(r"elevation [0-9.e+]+ m at km 0\.\d+ is outside the -500 to 9000 m", one_line_error(capsys))
    cliff = [500.0 + (400.0 if i >= 30 else 0.0) for i in range(60)]  # a 400 m step within one 27 m segment
    assert cli.main(["route", "--routes-dir", str(tmp_path), "import", "t", str(gpx_file(tmp_path / "b.gpx", pts, cliff)),
                     "--smooth-m", "20"]) == 2
    assert "steeper than any paved road" in one_line_error(capsys)


def test_a_route_across_the_antimeridian_is_resampled_the_short_way(tmp_path):
    lat = np.array([-17.0, -17.0, -17.0])
    lon = np.array([179.99, -179.995, -179.98])
    p = build_profile(lat, lon, lambda a, b, s: (np.full(len(s), 10.0), {"cell_m": 30.0}),
                      lambda seg, keep: np.full(len(seg), 20.0), 10.0, 0.0)
    assert p.distance_m[-1] == pytest.approx(cumulative_m(lat, lon)[-1]) and p.distance_m[-1] < 5000
    assert np.all(np.abs(p.lon) > 179.9)


def test_a_network_in_pieces_is_refused_listing_them_unless_the_largest_is_asked_for():
    a = {"id": 1, "tags": {}, "geometry": [(44.0, -73.0 + 0.001 * i) for i in range(60)]}   # ~4.8 km
    b = {"id": 2, "tags": {}, "geometry": [(44.2, -73.0 + 0.001 * i) for i in range(20)]}   # 22 km away
    with pytest.raises(RouteGapError, match=r"2 disconnected pieces \(4\.7\d km, 1\.5\d km\).*--largest-piece"):
        assemble([a, b])
    line = assemble([a, b], largest_piece=True)
    assert len(line.lat) == 60
    many = [{"id": i, "tags": {}, "geometry": [(44.0 + 0.01 * i, -73.0), (44.0 + 0.01 * i, -72.9999)]}
            for i in range(20_000)]
    with pytest.raises(RouteGapError, match="20000 disconnected pieces"):
        assemble(many)


def test_the_ends_of_a_comb_are_its_two_farthest_dead_ends():
    spine = [(44.0, -73.0 + 0.001 * i) for i in range(2001)]
    teeth = [{"id": 10 + i, "tags": {}, "geometry": [spine[i], (44.0003, spine[i][1])]} for i in range(0, 2001, 2)]
    line = assemble([{"id": 1, "tags": {}, "geometry": spine}] + teeth)
    ends = sorted([line.lon[0], line.lon[-1]])
    assert ends[0] == pytest.approx(-73.0) and ends[1] == pytest.approx(-71.0)


def test_a_route_shorter_than_the_spacing_ends_at_its_last_point():
    lat, lon = np.array([44.0, 44.00003]), np.array([-73.0, -73.0])
    p = build_profile(lat, lon, lambda a, b, s: (np.full(len(s), 10.0), {}),
                      lambda seg, keep: np.full(len(seg), 20.0), 10.0, 0.0)
    assert p.distance_m.tolist() == pytest.approx([0.0, cumulative_m(lat, lon)[-1]])
    assert p.lat[-1] == pytest.approx(44.00003)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(pts=st.lists(st.tuples(st.floats(44.0, 44.05), st.floats(-73.05, -73.0)), min_size=0, max_size=40),
       order=st.booleans())
def test_route_import_refuses_with_one_line_or_keeps_the_geodesic_length(tmp_path_factory, pts, order):
    """Random point files: either a one-line refusal, or a route as long as the points' geodesic path."""
    tmp = tmp_path_factory.mktemp("prop")
    if order:
        pts = sorted(pts)
    f = tmp / "p.csv"
    f.write_text("lat,lon,elevation_m\n" + "".join(f"{a},{b},100\n" for a, b in pts))
    out = tmp / "routes"
    import contextlib
    import io

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = cli.main(["route", "--routes-dir", str(out), "import", "p", str(f), "--smooth-m", "0"])
    if code == 0:
        df, meta = read_route(out, "p")
        arr = np.array(pts)
        keep = np.concatenate([[True], np.any(np.diff(arr, axis=0) != 0, axis=1)])
        length = cumulative_m(arr[keep, 0], arr[keep, 1])[-1]
        assert df.distance_m.iloc[-1] == pytest.approx(length, rel=1e-6, abs=1e-3)
    else:
        assert code == 2
        lines = err.getvalue().strip().splitlines()
        assert len(lines) == 1 and lines[0].startswith("aevtool: error: "), lines
        assert not out.exists() or not list(out.glob("p*"))


# ---- one-line errors -------------------------------------------------------------------------------------
def test_out_that_is_a_file_is_a_one_line_error(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert cli.main(["drive-cycle", "us06", "--out", str(f)]) == 2
    assert "is a file" in one_line_error(capsys)
    assert f.read_text() == "x"


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_a_read_only_out_folder_is_a_one_line_error(tmp_path, capsys):
    ro = tmp_path / "ro"
    ro.mkdir(mode=0o500)
    assert cli.main(["drive-cycle", "us06", "--out", str(ro / "x")]) == 2
    one_line_error(capsys)


def test_cache_dir_that_is_a_file(tmp_path, capsys):
    f = tmp_path / "c"
    f.write_text("x")
    assert cli.main(["route", "fetch", "x", "--ways", "1", "--cache-dir", str(f), "--offline"]) == 2
    assert "is a file" in one_line_error(capsys)


@pytest.mark.parametrize("gpx, match", [
    ("<gpx><trk><trkseg><trkpt lat='44' lon='-73'>", "not a readable GPX"),
    ("<gpx><trk><trkseg><trkpt lon='-73'/><trkpt lat='44.1' lon='-73'/></trkseg></trk></gpx>", "trkpt number 1 has no finite numeric lat"),
    ("<gpx><trk><trkseg><trkpt lat='nan' lon='-73'/><trkpt lat='44.1' lon='-73'/></trkseg></trk></gpx>",
     "trkpt number 1 has no finite numeric lat"),
    ('<!DOCTYPE x [<!ENTITY a "aaaa">]><gpx><wpt lat="1" lon="2">&a;</wpt></gpx>', "not a readable GPX"),
])
def test_malformed_gpx_is_a_one_line_error(tmp_path, capsys, gpx, match):
    f = tmp_path / "t.gpx"
    f.write_text(gpx)
    assert cli.main(["route", "--routes-dir", str(tmp_path / "r"), "import", "t", str(f)]) == 2
    assert re.search(match, one_line_error(capsys))


@pytest.mark.parametrize("rows, match", [
    ("0,0,0\nnan,1,0\n2,1,0\n", "cycSecs in row 2 is nan"),
    ("0,0,0\n1,inf,0\n2,1,0\n", "cycMps in row 2 is inf"),
    ("0,0,0\n1,1,nan\n2,1,0\n", "cycGrade in row 2 is nan"),
    ("0,0,0\n1,0,0\n2,0,0\n", "never moves"),
    ("0,0,0\n1,200,0\n2,200,0\n", r"cycMps = 200 m/s at 1 s is outside \[0, 70\] m/s"),
    ("0,0,0\n0.002,1,0\n", "lasts 0.002 s, shorter than one 1 s plant step"),
])
def test_bad_drive_cycles_are_refused(tmp_path, capsys, rows, match):
    f = tmp_path / "c.csv"
    f.write_text("cycSecs,cycMps,cycGrade\n" + rows)
    assert cli.main(["drive-cycle", str(f), "--out", str(tmp_path / "o")]) == 2
    assert re.search(match, one_line_error(capsys))


def test_soc_below_the_presets_floor_is_refused(params, capsys):
    assert cli.main(["drive-cycle", "udds", "--soc", "0.01"]) == 2
    b = params.battery
    assert f"--soc 0.01 is outside ({b.soc_min:g}, {b.soc_max:g}]" in one_line_error(capsys)


def test_a_fractional_node_count_is_refused(params):
    from aevtool.params import ParameterError

    with pytest.raises(ParameterError, match=r"mpc\.nodes = 24\.5 must be a whole number"):
        params.replace(mpc={"nodes": 24.5})


@pytest.mark.parametrize("option, value, match", [
    ("--smooth-m", "-5", r"argument --smooth-m: '-5' is outside the allowed range \[0, 5000\] m"),
    ("--smooth-m", "1e9", r"argument --smooth-m: '1e9' is outside"),
    ("--spacing", "1e-6", r"argument --spacing: '1e-6' is outside the allowed range \[1, 1000\] m"),
    ("--spacing", "nan", r"argument --spacing: 'nan' is outside"),
    ("--speed-limit-mph", "0", r"argument --speed-limit-mph: '0' is outside the allowed range \[3, 220\] mph"),
    ("--speed-limit-mph", "1e307", r"argument --speed-limit-mph: '1e307' is outside"),
])
def test_route_sizes_and_limits_outside_their_ranges_are_refused_before_any_work(tmp_path, capsys, option, value,
                                                                                  match):
    f = gpx_file(tmp_path / "t.gpx", track(30))
    assert cli.main(["route", "--routes-dir", str(tmp_path), "import", "t", str(f), option, value]) == 2
    assert re.search(match, one_line_error(capsys))
    assert not list(tmp_path.glob("t*.json"))


def test_the_cli_ranges_are_the_librarys(tmp_path):
    """The command line's bounds on --spacing and --smooth-m are the route pipeline's own."""
    from aevtool.route.profile import SIGMA_MAX_M, SPACING_RANGE_M, check_spacing

    parser = cli.build_parser()
    for lo, hi, flag in ((*SPACING_RANGE_M, "--spacing"), (0.0, SIGMA_MAX_M, "--smooth-m")):
        for v in (lo, hi):
            parser.parse_args(["route", "import", "t", "f.gpx", flag, repr(v)])
        for v in (lo * 0.999 - 1e-9, hi * 1.001):
            with pytest.raises(SystemExit):
                parser.parse_args(["route", "import", "t", "f.gpx", flag, repr(v)])
    with pytest.raises(ValueError, match=r"--spacing 1e-06: the resampling step must lie in \[1, 1000\] m"):
        check_spacing(1e-6, None)
    with pytest.raises(ValueError, match=r"--smooth-m 1000000000.0: the smoothing sigma must lie in \[0, 5000\] m"):
        check_spacing(10.0, 1e9)


def test_speed_limits_a_case_study_cannot_drive_are_never_written(tmp_path):
    """A CSV with a limit of 0, -5, 1e307 or NaN m/s is refused, and a good route of that name stays."""
    good = tmp_path / "good.csv"
    lat = 44.0 + np.arange(30) * 1e-3
    import pandas as pd

    pd.DataFrame({"lat": lat, "lon": -73.0, "elevation_m": 400.0, "speed_limit_mps": 20.0}).to_csv(good, index=False)
    assert cli.main(["-q", "route", "--routes-dir", str(tmp_path / "r"), "import", "road", str(good)]) == 0
    before = read_route(tmp_path / "r", "road")[0]
    for bad in (0.0, -5.0, 1e307, float("nan")):
        path = tmp_path / "bad.csv"
        limits = np.full(30, 20.0)
        limits[12] = bad
        pd.DataFrame({"lat": lat, "lon": -73.0, "elevation_m": 400.0, "speed_limit_mps": limits}).to_csv(path, index=False)
        assert cli.main(["-q", "route", "--routes-dir", str(tmp_path / "r"), "import", "road", str(path)]) == 2
        assert read_route(tmp_path / "r", "road")[0].equals(before)


def test_a_route_the_reader_refuses_is_never_committed(tmp_path):
    p = profile()
    p.speed_limit_mps[3] = float("inf")
    with pytest.raises(RouteError, match="non-finite values"):
        write_route(tmp_path, "r", p, {"source": "test"})
    assert not list(tmp_path.glob("r*"))


def test_route_list_checks_what_a_read_checks(tmp_path, capsys):
    write_route(tmp_path, "r", profile(), {"source": "test"})
    csv = next(tmp_path.glob("r.*.csv"))
    csv.write_text(csv.read_text()[:200])           # truncated: the checksum fails
    rows = store.list_routes(tmp_path)
    assert rows[0]["name"] == "r" and "checksum" in rows[0]["error"]
    csv.unlink()                                    # missing
    assert "missing" in store.list_routes(tmp_path)[0]["error"]


def test_messages_show_plain_numbers():
    assert cli._clean("latitude np.float64(44.09) and (np.float64(1.0), np.int64(3))") == "latitude 44.09 and (1.0, 3)"
    assert cli._clean(f"http://h/x?demtype=S&API_Key={SECRET}&b=1") == "http://h/x?demtype=S&API_Key=***&b=1"


def test_written_files_follow_the_umask(tmp_path):
    from aevtool.fileio import atomic_write_text

    old = os.umask(0o022)
    try:
        import aevtool.fileio as fio

        fio._MODE = None
        atomic_write_text(tmp_path / "a.txt", "x")
    finally:
        os.umask(old)
        fio._MODE = None
    assert stat.S_IMODE((tmp_path / "a.txt").stat().st_mode) == 0o644


def test_ctrl_c_exits_130_without_a_traceback(monkeypatch, capsys):
    def interrupted(args):
        raise KeyboardInterrupt

    parser = cli.build_parser
    monkeypatch.setattr(cli, "build_parser", lambda: _with_func(parser(), interrupted))
    assert cli.main(["presets"]) == 130
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err


def _with_func(parser, func):
    parse = parser.parse_args

    def parse_args(argv=None):
        ns = parse(argv)
        ns.func = func
        return ns

    parser.parse_args = parse_args
    return parser


# ---- outputs -----------------------------------------------------------------------------------------------
def test_a_second_run_into_one_folder_leaves_no_stale_file_and_keeps_the_users(tmp_path, capsys):
    out = tmp_path / "o"
    assert cli.main(["case-study", "1", "--strategy", "propulsion-priority", "--out", str(out)]) == 0
    (out / "figures" / "mine.txt").write_text("keep")
    (out / "notes.md").write_text("keep")
    stale = {p.relative_to(out) for p in out.rglob("*") if p.is_file()}
    assert cli.main(["drive-cycle", "us06", "--out", str(out)]) == 0
    now = {p.relative_to(out) for p in out.rglob("*") if p.is_file()}
    assert (out / "figures" / "mine.txt").read_text() == "keep" and (out / "notes.md").read_text() == "keep"
    summary = json.loads((out / "summary.json").read_text())
    assert summary["command"] == "drive-cycle us06"
    assert now <= stale | {Path(".aevtool-outputs.json")}
    listed = set(json.loads((out / ".aevtool-outputs.json").read_text())["files"])
    assert {str(p) for p in now} - listed == {"figures/mine.txt", "notes.md", ".aevtool-outputs.json"}


@pytest.mark.slow
def test_tune_exits_0_when_the_report_is_written_and_1_with_strict(tmp_path, capsys):
    spec = tmp_path / "spec.toml"
    spec.write_text('[battery]\nambient_K = [268.15]\ngains_ApK = [1.0, 2.0, 2]\n'
                    '[cabin]\nambient_K = [283.15]\ngains_rpmpK = [1.0, 2.0, 2]\n')
    args = ["tune", "--spec", str(spec), "--out", str(tmp_path / "t"), "--no-case-study"]
    assert cli.main(args) == 0
    assert (tmp_path / "t" / "report.md").is_file()
    assert cli.main(args + ["--strict"]) == 1
    assert "--strict" in capsys.readouterr().err


# ---- interrupts, with real signals ---------------------------------------------------------------------------
def _marked_processes(mark: str) -> list[int]:
    """Processes (other than this one) whose environment carries `mark`."""
    found = []
    for p in Path("/proc").iterdir():
        if p.name.isdigit() and int(p.name) != os.getpid():
            try:
                if mark.encode() in (p / "environ").read_bytes():
                    found.append(int(p.name))
            except OSError:
                pass
    return found


def _interrupt(args: list[str], after_s: float, tmp_path, ready=None, sig=None, env_extra=None):
    """Run `aevtool ARGS` in a subprocess, send it SIGINT (or `sig`) after `after_s` s (or once `ready(mark, pid)`
    holds, given the mark every process it starts carries and its own pid), and return (exit code, seconds from the
    signal to the exit, stderr, the processes it left)."""
    import signal
    import subprocess
    import sys
    import time
    import uuid

    mark = f"AEVTOOL_TEST_MARK={uuid.uuid4().hex}"
    env = {**os.environ, mark.split("=")[0]: mark.split("=")[1], **(env_extra or {})}
    # Ctrl-C's default action in the command, whatever this process inherited (a shell's background job
    # ignores SIGINT, and a Python started with SIGINT ignored never raises KeyboardInterrupt)
    proc = subprocess.Popen([sys.executable, "-m", "aevtool.cli", *args], env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, cwd=tmp_path,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    t0 = time.perf_counter()
    while time.perf_counter() - t0 < after_s + 60 and not (ready(mark, proc.pid) if ready else time.perf_counter() - t0 >= after_s):
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT if sig is None else sig)
    t1 = time.perf_counter()
    try:
        _, err = proc.communicate(timeout=30)
    finally:
        proc.kill()
    waited = time.perf_counter() - t1
    time.sleep(0.5)
    left = _marked_processes(mark)
    for pid in left:
        os.kill(pid, signal.SIGKILL)
    return proc.returncode, waited, err, left


def _loaded(pid: int, library: str) -> bool:
    """Whether process `pid` has mapped a shared library whose path names `library`."""
    try:
        return library in (Path("/proc") / str(pid) / "maps").read_text()
    except OSError:
        return False


def _forked_with(library: str | None):
    """`ready` for :func:`_interrupt`: once a process forked by the command (one of its marked processes other
    than itself) is alive, and has `library` mapped if given."""
    def ready(mark, pid) -> bool:
        return any(p != pid and (library is None or _loaded(p, library)) for p in _marked_processes(mark))

    return ready


def _in_osqp_for(seconds: float):
    """`ready` for :func:`_interrupt`: `seconds` after the command itself has loaded OSQP (the MPC's reset, just
    before its first iterations; a run of it lasts seconds)."""
    import time

    seen = []

    def ready(mark, pid) -> bool:
        if not seen and _loaded(pid, "osqp"):
            seen.append(time.perf_counter())
        return bool(seen) and time.perf_counter() - seen[0] >= seconds

    return ready


@pytest.mark.parametrize("when", ["mpc here", pytest.param("mpc beside", marks=pytest.mark.slow),
                                  pytest.param("figure", marks=pytest.mark.slow)])
def test_ctrl_c_stops_a_case_study_at_once_with_130(tmp_path, monkeypatch, when):
    """SIGINT during the MPC's run in the command itself (`--strategy mpc`: OSQP catches it in its iterations),
    while a comparison's MPC runs in a forked process, or while a run's figure is drawn in one (a forked process
    with matplotlib's font library mapped: the MPC's is forked before matplotlib is loaded): the command stops
    within seconds, exits 130, leaves no process and leaves --out as it was (here: absent)."""
    if when != "mpc here" and (os.cpu_count() or 1) < 2:
        pytest.skip("work is forked beside the command only with a core to spare")
    monkeypatch.chdir(tmp_path)
    args = ["case-study", "1", "--no-optimal", "--out", "o"] + (["--strategy", "mpc"] if when == "mpc here" else [])
    ready = {"mpc here": _in_osqp_for(0.5), "mpc beside": _forked_with(None), "figure": _forked_with("ft2font")}[when]
    code, waited, err, left = _interrupt(args, 0.0, tmp_path, ready)
    assert code == 130 and "interrupted" in err and waited < 5.0 and left == [], err[-800:]
    assert not (tmp_path / "o" / "comparison.md").exists()
    assert not list((tmp_path / "o").glob(".aevtool-new-*"))


@pytest.mark.parametrize("sig, code", [("SIGTERM", 143), ("SIGHUP", 129)])
def test_sigterm_and_sighup_stop_a_comparison_as_ctrl_c_does(tmp_path, monkeypatch, sig, code):
    """SIGTERM or SIGHUP while a comparison's MPC runs in a forked process: the command takes Ctrl-C's path, exits
    128 + the signal, leaves no process, no staging folder in --out and no temporary figure folder."""
    import signal

    if (os.cpu_count() or 1) < 2:
        pytest.skip("work is forked beside the command only with a core to spare")
    monkeypatch.chdir(tmp_path)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    got, waited, err, left = _interrupt(["case-study", "1", "--no-optimal", "--out", "o"], 0.0, tmp_path,
                                        _forked_with(None), sig=getattr(signal, sig), env_extra={"TMPDIR": str(tmp)})
    assert got == code and f"terminated ({sig})" in err and waited < 5.0 and left == [], err[-800:]
    assert not list((tmp_path / "o").glob(".aevtool-new-*")) and not list(tmp.glob("aevtool-figures-*"))


def test_a_forked_child_dies_with_its_parent_killed_outright(tmp_path):
    """SIGKILL runs no handler: the comparison's forked MPC process, which asked to be killed with its parent, is gone
    within a second of the parent."""
    import signal

    if (os.cpu_count() or 1) < 2:
        pytest.skip("work is forked beside the command only with a core to spare")
    code, waited, err, left = _interrupt(["case-study", "1", "--no-optimal", "--out", "o"], 0.0, tmp_path,
                                         _forked_with(None), sig=signal.SIGKILL)
    assert code == -signal.SIGKILL and left == []


@pytest.mark.slow
@pytest.mark.parametrize("command", ["sweep", "pareto"])
def test_sigterm_stops_a_sweep_and_a_pareto_and_leaves_no_worker(tmp_path, command):
    """SIGTERM to a sweep at its first checkpoint, or to a pareto study once its workers run the MPC: exit 143, no
    worker left, the sweep's finished rows kept."""
    import signal

    if command == "sweep":
        spec = tmp_path / "s.toml"
        spec.write_text('[sweep]\nbase = "case-study-1"\nstrategies = ["propulsion-priority", "distance-preheat"]\n'
                        '[axes]\ninitial_soc = [0.2, 0.4, 200]\ndistance_scale = [0.3, 0.3, 1]\n')
        args, ready = ["sweep", str(spec), "--workers", "2", "--out", "o"], \
            (lambda mark, pid: (tmp_path / "o" / "results.partial.parquet").is_file())
    else:
        args, ready = ["pareto", "1", "--time-values", "1,10", "--workers", "2", "--out", "o"], _forked_with("osqp")
    code, waited, err, left = _interrupt(args, 0.0, tmp_path, ready, sig=signal.SIGTERM)
    assert code == 143 and waited < 5.0 and left == [], err[-800:]
    assert not list((tmp_path / "o").glob(".aevtool-new-*"))


@pytest.mark.slow
def test_ctrl_c_stops_a_sweep_keeps_its_rows_and_leaves_no_worker(tmp_path):
    """SIGINT at the sweep's first checkpoint (CHECKPOINT_S): the sweep is long enough (a baseline run on a third
    of case study 1 takes about 0.1 s) to be still running there."""
    cases = 200
    spec = tmp_path / "s.toml"
    spec.write_text('[sweep]\nbase = "case-study-1"\nstrategies = ["propulsion-priority", "distance-preheat"]\n'
                    f'[axes]\ninitial_soc = [0.2, 0.4, {cases}]\ndistance_scale = [0.3, 0.3, 1]\n')
    code, waited, err, left = _interrupt(["sweep", str(spec), "--workers", "2", "--out", "o"], 0.0, tmp_path,
                                         ready=lambda mark, pid: (tmp_path / "o" / "results.partial.parquet").is_file())
    assert code == 130 and waited < 5.0 and left == []
    import pandas as pd

    rows = pd.read_parquet(tmp_path / "o" / "results.partial.parquet")
    assert 0 < len(rows) < 2 * cases and (rows.error == "").all()


def test_a_short_last_step_makes_no_spurious_grade_at_the_end(tmp_path):
    """A GPX track 2.55 m past a whole number of spacings on a 5 % climb with 1 m noise: the old
    resampling's 2.55 m last step, smoothed as if 10 m, gave 10 % there; now no grade exceeds the
    climb's (the filter's held ends only flatten it)."""
    n = 200
    lat, lon = 44.1 + np.arange(n) * 2e-4, np.full(n, -71.6)
    s = cumulative_m(lat, lon)
    target = np.floor(s[-1] / 10) * 10 + 2.55
    lat[-1] = lat[-2] + (lat[-1] - lat[-2]) * (target - s[-2]) / (s[-1] - s[-2])
    s = cumulative_m(lat, lon)
    z = 500 + 0.05 * s + np.random.default_rng(3).normal(0, 1.0, n)
    gpx = gpx_file(tmp_path / "t.gpx", list(zip(lat, lon)), ele=[f"{e:.2f}" for e in z])
    assert cli.main(["-q", "route", "--routes-dir", str(tmp_path), "import", "t", str(gpx)]) == 0
    df, _ = read_route(tmp_path, "t")
    assert df.distance_m.iloc[-1] == pytest.approx(s[-1]) and 10.0 <= np.diff(df.distance_m)[-1] <= 15.0
    assert df.grade.max() < 0.053 and df.grade.iloc[-5:].max() < 0.05


def test_a_route_import_leaves_only_the_route_in_its_folder(tmp_path):
    gpx = gpx_file(tmp_path / "t.gpx", track(50))
    routes = tmp_path / "routes"
    assert cli.main(["-q", "route", "--routes-dir", str(routes), "import", "t", str(gpx)]) == 0
    assert sorted(p.name for p in routes.iterdir() if not p.name.endswith(".csv")) == ["t.json"]
    assert not [p for p in routes.iterdir() if p.name.startswith(".")]


def test_route_list_and_show_look_where_a_case_study_looks(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)            # outside the checkout: no ./routes
    assert cli.main(["route", "list"]) == 0
    assert "high-peaks-byway" in capsys.readouterr().out
    assert cli.main(["route", "show", "high-peaks-byway", "--out", str(tmp_path / "f.png")]) == 0
    out = capsys.readouterr().out
    assert "speed limit 24.6 m/s (55 mph, 89 km/h) throughout" in out
    assert "APPROXIMATION: from published waypoints" in out and "APPROXIMATION: APPROXIMATION" not in out


def test_a_nan_elevation_is_filled_like_a_null_not_retried(httpserver, tmp_path):
    """A server that writes NaN for a void (JSON's NaN) gets the null's treatment: filled along the route and counted,
    one request, the answer cached."""
    httpserver.expect_ordered_request("/v1/srtm30m").respond_with_data(
        '{"status": "OK", "results": [{"elevation": NaN}, {"elevation": 300.0}, {"elevation": 302.0}]}')
    p = OpenTopoDataProvider(fetcher(tmp_path), httpserver.url_for("/v1/srtm30m"), 0.0)
    values, info = p.elevations([44.0, 44.001, 44.002], [-73.0, -73.0, -73.0])
    assert np.isnan(values[0]) and values[1:].tolist() == [300.0, 302.0] and info["null_elevations"] == 1
    assert len(httpserver.log) == 1


def test_redaction_hides_secrets_not_the_words_around_them():
    """A secret's value is hidden wherever it stands (query, JSON, name:value, URL user-info); the prose of a message
    that names the variable is kept whole."""
    from aevtool.route.http import redact

    assert redact("opentopography needs an API key: set OPENTOPOGRAPHY_API_KEY or pass --api-key") == \
        "opentopography needs an API key: set OPENTOPOGRAPHY_API_KEY or pass --api-key"
    assert redact("GET /x?api_key=abc123&n=1") == "GET /x?api_key=***&n=1"
    assert redact('{"token": "abcd1234"}') == '{"token": "***"}'
    assert redact("apikey = zzzz9999, key:qqqq1111") == "apikey = ***, key:***"
    assert redact("https://user:pw@host/x") == "https://***@host/x"


def test_a_relation_that_lists_a_way_twice_keeps_its_member_order():
    """OSM relations may list one way twice: its first place in the list is its order, so the route still runs in the
    relation's member order (not between the two farthest ends)."""
    from aevtool.route.overpass import assemble, parse_ways

    def way(ref, lons):
        return {"type": "way", "ref": ref, "role": "", "geometry": [{"lat": 44.0, "lon": x} for x in lons]}

    members = [way(1, [-73.00, -73.01]), way(2, [-73.01, -73.02]), way(3, [-73.02, -73.03]), way(2, [-73.01, -73.02])]
    answer = json.dumps({"elements": [{"type": "relation", "id": 9, "members": members}]})
    ways = parse_ways(answer)
    assert [w["id"] for w in ways] == [1, 2, 3] and [w["member_index"] for w in ways] == [0, 1, 2]
    line = assemble(ways)
    assert "member order" in line.direction and line.lon[0] == pytest.approx(-73.00)


def test_simulate_names_a_step_that_is_not_a_number(params):
    import aevtool as aev

    with pytest.raises(ValueError, match=r"simulate\(dt = '1'\): give a step in s, a number in \(0, 10\]"):
        aev.simulate(params, aev.case_study_1(), aev.make_strategy("propulsion-priority"), dt="1")


def test_a_closed_pipe_ends_the_command_quietly(tmp_path):
    """`aevtool presets paper | true`: the reader has gone before the command writes; it exits 141 (128 + SIGPIPE, as
    other command-line tools do) and writes nothing to stderr."""
    import subprocess
    import sys

    p = subprocess.run(f"{sys.executable} -m aevtool.cli presets paper | true; exit ${{PIPESTATUS[0]}}", shell=True,
                       executable="/bin/bash", capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 141 and p.stderr == "", p.stderr


def test_a_preset_whose_file_name_holds_a_newline_writes_toml_that_reads_back(tmp_path):
    """presets FILE --out writes its header comment escaped and its values by a TOML writer: the file reads back into
    the same parameters whatever the name holds."""
    import aevtool as aev
    from aevtool import cli
    from aevtool.params import to_toml

    odd = tmp_path / 'a\nb "c".toml'
    odd.write_text(to_toml(aev.load_preset("realistic")))
    out = tmp_path / "out.toml"
    assert cli.main(["-q", "presets", str(odd), "--out", str(out)]) == 0
    back = aev.load_preset(str(out))
    assert {k: v for k, v in back.as_dict().items() if k != "preset"} == \
        {k: v for k, v in aev.load_preset("realistic").as_dict().items() if k != "preset"}


def test_an_error_line_is_capped(capsys, tmp_path):
    """A value that is a whole file does not become a megabyte-long error line."""
    from aevtool import cli

    assert cli.main(["charge", "--soc", "0.2", "--battery-temp", "290", "--preset", "x" * 200_000,
                     "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and len(err) < 800 and "characters)" in err
