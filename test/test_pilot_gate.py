"""
The console's gate without ROS.

Token on every request, the page's files and nothing else, relay subprotocols.
"""

import http.client
import json

import pytest

from affordance_ros.pilot.gate import Gate

TOKEN = "gate-token-for-tests-0123456789"


@pytest.fixture()
def page(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (site / "index.html").write_text("<html>pilot</html>")
    (site / "app.js").write_text("console.log(1)")
    (tmp_path / "secret.txt").write_text("not for clients")
    return site


def get(port, path, headers=None):
    conn = http.client.HTTPConnection("127.0.0.1", port, timeout=10)
    conn.request("GET", path, headers=headers or {})
    r = conn.getresponse()
    body = r.read()
    conn.close()
    return r.status, dict(r.getheaders()), body


@pytest.fixture()
def gate(page):
    events = []
    g = Gate(
        "127.0.0.1",
        0,
        1,
        TOKEN,
        static_dir=str(page),
        on_event=lambda lvl, text: events.append(text),
    )
    g.start()
    yield g, events
    g.stop()


def test_every_request_needs_the_token(gate):
    g, events = gate
    assert get(g.port, "/")[0] == 401
    assert get(g.port, "/?token=wrong")[0] == 401
    assert get(g.port, "/app.js")[0] == 401
    status, headers, body = get(g.port, f"/?token={TOKEN}")
    assert (
        status == 200
        and body == b"<html>pilot</html>"
        and headers["Content-Type"].startswith("text/html")
    )
    cookie = headers["Set-Cookie"].split(";")[0]
    assert "HttpOnly" in headers["Set-Cookie"] and "SameSite=Strict" in headers["Set-Cookie"]
    status, headers, body = get(g.port, "/app.js", {"Cookie": cookie})  # the page's own requests
    assert status == 200 and headers["Content-Type"] == "text/javascript"
    assert get(g.port, "/app.js", {"Authorization": f"Bearer {TOKEN}"})[0] == 200
    assert g.refused == 3 and all(TOKEN not in e for e in events) and len(events) == 3


@pytest.mark.parametrize(
    "path", ["/../secret.txt", "/%2e%2e/secret.txt", "/nothing.js", "/..%2fsecret.txt"]
)
def test_only_the_page_directory_is_served(gate, path):
    g, _ = gate
    status, _, body = get(g.port, path, {"Authorization": f"Bearer {TOKEN}"})
    assert status == 404 and b"not for clients" not in body


def test_websocket_needs_a_foxglove_subprotocol(gate):
    from websockets.exceptions import InvalidStatus
    from websockets.sync.client import connect

    g, _ = gate
    with pytest.raises(InvalidStatus) as info:
        connect(f"ws://127.0.0.1:{g.port}/?token={TOKEN}", subprotocols=["chat"], open_timeout=5)
    assert info.value.response.status_code == 400


def test_no_token_configured_serves_loopback_clients(page):
    g = Gate("127.0.0.1", 0, 1, "", static_dir=str(page))
    g.start()
    try:
        status, headers, _ = get(g.port, "/")
        assert status == 200 and "Set-Cookie" not in headers
    finally:
        g.stop()


def test_relays_to_the_foxglove_server():
    import foxglove
    from websockets.sync.client import connect

    server = foxglove.start_server(name="relay-test", host="127.0.0.1", port=0)
    g = Gate("127.0.0.1", 0, server.port, TOKEN)
    g.start()
    try:
        for sub in ("foxglove.sdk.v1", "foxglove.websocket.v1"):
            with connect(
                f"ws://127.0.0.1:{g.port}/?token={TOKEN}", subprotocols=[sub], open_timeout=5
            ) as ws:
                assert ws.subprotocol == sub
                info = json.loads(ws.recv(timeout=5))
                assert info["op"] == "serverInfo" and info["name"] == "relay-test"
    finally:
        g.stop()
        server.stop()
