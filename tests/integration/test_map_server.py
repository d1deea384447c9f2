"""The live map's web server (fleet.gcs.serve) on loopback: pages, layout, feed, token, commands."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request

import pytest

from fleet.gcs.picture import Picture
from fleet.gcs.serve import Feed, MapServer


def _server(commander=None, token=None, host="127.0.0.1") -> MapServer:
    snap = {"fleet": "t", "drones": [{"uav": 1, "status": "alive", "state": "search"}]}
    feed = Feed(lambda: snap, Picture(None), threading.Lock())
    return MapServer(host, 0, feed, {"fleet": "t", "area": [], "uavs": []}, commander, token).start()


def _get(url: str, headers: dict | None = None) -> tuple[int, bytes]:
    req = urllib.request.Request(url, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=5) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as exc:
        with exc:  # its response holds a socket
            return exc.code, exc.read()


def test_the_page_its_assets_and_the_layout_come_from_the_server_itself():
    srv = _server()
    try:
        status, page = _get(srv.url)
        assert status == 200 and b"/static/map.js" in page
        for asset in ("map.js", "map.css"):
            assert _get(f"{srv.url}static/{asset}")[0] == 200
        assert b"http" not in page.replace(b'xmlns="http://www.w3.org/2000/svg"', b"")
        assert json.loads(_get(f"{srv.url}api/layout")[1])["fleet"] == "t"
        assert _get(f"{srv.url}static/../../etc/passwd")[0] == 404
    finally:
        srv.close()


def test_the_feed_streams_frames_of_the_whole_fleet():
    srv = _server()
    try:
        with urllib.request.urlopen(f"{srv.url}api/feed", timeout=5) as r:
            assert r.headers["Content-Type"] == "text/event-stream"
            frames = []
            while len(frames) < 3:
                line = r.readline()
                if line.startswith(b"data: "):
                    frames.append(json.loads(line[6:]))
        assert all(f["drones"][0]["uav"] == 1 for f in frames)
    finally:
        srv.close()


def test_another_address_than_loopback_needs_a_token_and_every_request_carries_it():
    with pytest.raises(ValueError, match="needs an operator token"):
        _server(host="0.0.0.0")
    srv = _server(token="s3cret")
    try:
        assert _get(srv.url)[0] == 401
        assert _get(f"{srv.url}?token=wrong")[0] == 401
        assert _get(f"{srv.url}?token=s3cret")[0] == 200
        assert _get(f"{srv.url}api/layout", {"X-Fleet-Token": "s3cret"})[0] == 200
    finally:
        srv.close()


def test_a_command_goes_to_the_commander_and_its_answers_come_back():
    sent = []

    def commander(verb, uavs):
        sent.append((verb, uavs))
        return {"verb": verb, "answers": [{"uav": 2, "answer": "accepted", "why": ""}]}

    srv = _server(commander)
    try:
        req = urllib.request.Request(f"{srv.url}api/command", method="POST",
                                     data=json.dumps({"verb": "hold", "uavs": [2]}).encode())
        with urllib.request.urlopen(req, timeout=5) as r:
            assert json.loads(r.read())["answers"][0]["answer"] == "accepted"
        req = urllib.request.Request(f"{srv.url}api/command", method="POST", data=b"{not json")
        with pytest.raises(urllib.error.HTTPError) as bad:
            urllib.request.urlopen(req, timeout=5)
        assert bad.value.code == 400
        bad.value.close()
        assert sent == [("hold", [2])]
    finally:
        srv.close()
