"""The explore page's HTTP API, without a browser: every request validated, 4xx with a
message for bad ones, never a crash, nothing served outside the page's assets."""
import json
import threading
import urllib.error
import urllib.request

import pytest



@pytest.fixture(scope="module")
def server(small_index, tiny_model):
    from glyphvec.apps.explore import serve
    from glyphvec.apps.library import Library
    from glyphvec.apps.predict import Predictor
    lib = Library.load(small_index)
    # a 2-step model gives nearly the same curves for every A; set the second A apart so
    # that dragging from one to the other has to change the answer
    rows = [i for i in range(len(lib)) if chr(lib.letter[i]) == "A"]
    n = 4 * lib.curves["A"]
    lib.vectors[rows[1], :n:2] += 0.05
    srv = serve(lib, Predictor(tiny_model), "127.0.0.1", 0)
    t = threading.Thread(target=srv.serve_forever, daemon=True)
    t.start()
    yield f"http://127.0.0.1:{srv.server_address[1]}"
    srv.shutdown()
    srv.server_close()


def call(base, path, body=None, raw=None, method=None):
    data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
    req = urllib.request.Request(base + path, data=data, method=method,
                                 headers={"Content-Type": "application/json"})
    try:
        with urllib.request.urlopen(req, timeout=30) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


def test_page_and_assets_only(server):
    s, body = call(server, "/")
    assert s == 200 and b"glyphvec explore" in body
    assert call(server, "/app.js")[0] == 200
    for bad in ("/../pyproject.toml", "/web/index.html", "/%2e%2e/cli.py", "/etc/passwd"):
        s, body = call(server, bad)
        assert s == 404 and "error" in json.loads(body)


def test_start_drag_and_neighbours(server):
    s, body = call(server, "/api/letters")
    assert s == 200 and json.loads(body)["letters"] == list("ABCDO")
    glyphs = json.loads(call(server, "/api/glyphs?letter=A")[1])["glyphs"]
    assert len(glyphs) == 2  # box A and CFF A
    start = json.loads(call(server, "/api/start", {"row": glyphs[0]["row"]})[1])
    pts = start["points"]
    assert len(pts) == 2 * sum(start["loop_sizes"])
    first = json.loads(call(server, "/api/neighbors", {"letter": "A", "points": pts})[1])
    assert first["neighbors"][0]["row"] == glyphs[0]["row"]
    assert first["neighbors"][0]["distance"] < 1e-4  # points travel rounded to 1e-6
    # drag every point towards the other A: the nearest glyph changes
    other = json.loads(call(server, "/api/start", {"row": glyphs[1]["row"]})[1])["points"]
    s, body = call(server, "/api/neighbors", {"letter": "A", "points": other, "k": 1})
    assert s == 200 and json.loads(body)["neighbors"][0]["row"] == glyphs[1]["row"]


@pytest.mark.parametrize("path,body,status,word", [
    ("/api/neighbors", b"{not json", 400, "JSON"),
    ("/api/neighbors", b"[1, 2]", 400, "object"),
    ("/api/neighbors", b'{"letter": "A", "points": [[NaN, 0]]}', 400, "NaN"),
    ("/api/neighbors", {"letter": "Z", "points": []}, 404, "letter"),
    ("/api/neighbors", {"letter": "AB", "points": []}, 400, "letter"),
    ("/api/neighbors", {"letter": "A", "points": [[0, 0]]}, 400, "points"),
    ("/api/neighbors", {"letter": "A", "points": "x"}, 400, "points"),
    ("/api/neighbors", {"letter": "A", "points": [[1e300, 0]] * 38}, 400, "finite"),
    ("/api/neighbors", b'{"letter": "A", "points": [[Infinity, 0]]}', 400, "Infinity"),
    ("/api/neighbors", {"letter": "A", "points": [[0.5, 0.5]] * 38, "k": 0}, 400, "k"),
    ("/api/start", {"row": -1}, 400, "row"),
    ("/api/start", {"row": "3"}, 400, "row"),
    ("/api/upload", {"image": "%%%"}, 400, "base64"),
    ("/api/upload", {"image": "aGVsbG8="}, 400, "image"),
    ("/api/nothing", {}, 404, "endpoint"),
])
def test_bad_requests_get_4xx_with_a_message(server, path, body, status, word):
    raw = body if isinstance(body, bytes) else json.dumps(body).encode()
    s, out = call(server, path, raw=raw)
    assert s == status, out
    assert word.lower() in json.loads(out)["error"].lower()


def test_huge_body_refused_and_server_still_up(server):
    import http.client
    from urllib.parse import urlparse
    u = urlparse(server)
    conn = http.client.HTTPConnection(u.hostname, u.port, timeout=30)
    conn.putrequest("POST", "/api/neighbors")
    conn.putheader("Content-Length", str(5 << 20))  # refused before a byte of it is read
    conn.endheaders()
    r = conn.getresponse()
    assert r.status == 413 and "larger" in json.loads(r.read())["error"]
    conn.close()
    assert call(server, "/api/letters")[0] == 200


def upload_square(server):
    """POST a picture of a black square as an O; → the answer's JSON (status 200)."""
    import base64
    import io
    from PIL import Image
    im = Image.new("L", (100, 100), 255)
    im.paste(0, (20, 20, 80, 80))
    buf = io.BytesIO()
    im.save(buf, format="PNG")
    s, out = call(server, "/api/upload", {"image": base64.b64encode(buf.getvalue()).decode(),
                                          "letter": "O"})
    assert s == 200
    return json.loads(out)


def test_upload_an_image(server):
    doc = upload_square(server)
    assert doc["letter"] == "O" and len(doc["points"]) == 2 * sum(doc["loop_sizes"])


def test_a_glyph_that_would_start_folded_is_shown_straightened(server, monkeypatch):
    """The network's curves can double back on themselves (a thin hairpin, invisible when
    filled); the page gets them as vectorize --no-refine writes them, one curve made
    straight, the rest as predicted."""
    import numpy as np
    from glyphvec.apps.predict import Predictor
    from glyphvec.geometry.curves import CurveSet, Topology
    from glyphvec.geometry.structure import doubled_back
    real = Predictor.curves

    def folded(self, *a, **k):
        out = real(self, *a, **k)
        cs = out[0]
        p = cs.points.copy()
        a0, c0 = cs.segments[0, 0], cs.segments[0, 2]
        p[0, 1] = c0 + 0.6 * (c0 - a0)  # the control beyond the end, on the chord's line
        assert doubled_back(CurveSet(p, cs.topology).segments)[0]
        out[0] = CurveSet(p, cs.topology, cs.strokes, cs.transform, cs.character,
                          cs.template)
        folded.sent = p
        return out

    monkeypatch.setattr(Predictor, "curves", folded)
    doc = upload_square(server)
    pts = np.array(doc["points"]).reshape(-1, 2, 2)
    shown = CurveSet(pts, Topology(tuple(doc["loop_sizes"])))
    assert not doubled_back(shown.segments).any()
    sent = folded.sent
    assert np.allclose(pts[0, 1], 0.5 * (shown.segments[0, 0] + shown.segments[0, 2]),
                       atol=1e-6)
    assert np.allclose(pts[1:], sent[1:], atol=1e-6) and np.allclose(pts[0, 0], sent[0, 0],
                                                                     atol=1e-6)
