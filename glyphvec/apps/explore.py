"""``glyphvec explore``: a local page to browse a font collection by editing curves.

A small standard-library HTTP server (``http.server``), bound to 127.0.0.1 by default,
serving one page (``glyphvec/web/``) and a JSON API (docs/explore.md).  Every request is
validated: bad JSON, wrong shapes, NaN/inf, huge bodies and unknown letters get a 4xx with
a message; no file outside the page's own assets is ever served.
"""
from __future__ import annotations

import base64
import json
import math
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path

import numpy as np

ASSETS = {"/": ("index.html", "text/html; charset=utf-8"),
          "/app.js": ("app.js", "text/javascript; charset=utf-8")}
WEB = Path(__file__).resolve().parent.parent / "web"
MAX_BODY = 4 << 20  # an uploaded glyph image, base64: 4 MiB is plenty
MAX_K = 50


class ApiError(Exception):
    def __init__(self, status: int, message: str):
        super().__init__(message)
        self.status = status


class Explorer:
    """The state behind the API: the index and the model (loaded once)."""

    def __init__(self, lib, pred):
        self.lib, self.pred = lib, pred
        self.lock = threading.Lock()  # torch inference from several request threads

    def letter(self, value) -> str:
        if not isinstance(value, str) or len(value) != 1:
            raise ApiError(400, "letter: one character")
        if value not in self.pred.topologies or value not in self.lib.curves:
            raise ApiError(404, f"letter {value!r}: not in the model and the index")
        return value

    def points(self, value, ch: str) -> np.ndarray:
        n = self.pred.topologies[ch].n_curves
        if not isinstance(value, list) or len(value) != 2 * n:
            raise ApiError(400, f"points: a list of {2 * n} [x, y] pairs for {ch!r}")
        out = []
        for p in value:
            if (not isinstance(p, list) or len(p) != 2
                    or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                               for v in p)):
                raise ApiError(400, "points: each point is [x, y] with numbers")
            if not all(math.isfinite(v) and -1.0 <= v <= 2.0 for v in p):
                raise ApiError(400, "points: coordinates must be finite, canvas units "
                                    "(0..1, at most one canvas outside)")
            out.append(p)
        return np.array(out, np.float64).reshape(n, 2, 2)

    def shown(self, points, ch: str) -> list:
        """A glyph's points as the page draws them: a curve of the network's that doubles
        back on itself made straight, a small loop cut out and a hook straightened
        (:func:`glyphvec.geometry.fitting.untangled`, as ``eval --no-refine`` scores it),
        so that no glyph starts folded."""
        from glyphvec.geometry.curves import CurveSet
        from glyphvec.geometry.fitting import untangled
        cs = untangled(CurveSet(np.asarray(points, np.float64).reshape(-1, 2, 2),
                                       self.pred.topologies[ch]))
        return cs.points.reshape(-1, 2).round(6).tolist()

    def glyph(self, row: int) -> dict:
        ch = chr(int(self.lib.letter[row]))
        return {"row": int(row), **self.lib.describe(row),
                "loop_sizes": list(self.pred.topologies[ch].loop_sizes),
                "points": self.shown(self.lib.points(row), ch)}

    # -- endpoints ---------------------------------------------------------------------
    def letters(self) -> dict:
        return {"letters": sorted(set(self.lib.curves) & set(self.pred.topologies))}

    def glyphs(self, query: dict) -> dict:
        ch = self.letter(query.get("letter", [""])[0])
        rows = np.flatnonzero(self.lib.letter == ord(ch))[:500]
        return {"letter": ch, "glyphs": [{"row": int(r), **self.lib.describe(int(r))}
                                         for r in rows]}

    def start(self, body: dict) -> dict:
        row = body.get("row")
        if not isinstance(row, int) or isinstance(row, bool) or not 0 <= row < len(self.lib):
            raise ApiError(400, f"row: an integer in 0..{len(self.lib) - 1}")
        return self.glyph(row)

    def neighbors(self, body: dict) -> dict:
        ch = self.letter(body.get("letter"))
        pts = self.points(body.get("points"), ch)
        k = body.get("k", 7)
        if not isinstance(k, int) or isinstance(k, bool) or not 1 <= k <= MAX_K:
            raise ApiError(400, f"k: an integer in 1..{MAX_K}")
        hits = self.lib.search(ch, pts, k)
        return {"letter": ch, "neighbors": [dict(self.glyph(r), distance=round(d, 6))
                                            for r, d in hits]}

    def upload(self, body: dict) -> dict:
        data = body.get("image")
        if not isinstance(data, str):
            raise ApiError(400, "image: a base64 string of a PNG/JPEG file")
        try:
            raw = base64.b64decode(data, validate=True)
        except ValueError:
            raise ApiError(400, "image: not valid base64") from None
        import tempfile
        from glyphvec.apps.query import load_query
        from glyphvec.errors import GlyphvecError
        with tempfile.TemporaryDirectory() as d:
            p = Path(d) / "upload.png"
            p.write_bytes(raw)
            try:
                with self.lock:
                    ch = body.get("letter") or None
                    if ch is not None:
                        ch = self.letter(ch)
                    q = load_query(self.pred, str(p), ch)
                    cs = self.pred.curves([q.raster], [q.char], [q.transform])[0]
            except GlyphvecError as e:
                raise ApiError(400, f"image: {e.message}") from None
        return {"letter": q.char, "recognised": q.recognised,
                "loop_sizes": list(cs.topology.loop_sizes),
                "points": self.shown(cs.points, q.char)}


def make_handler(ex: Explorer):
    class Handler(BaseHTTPRequestHandler):
        server_version = "glyphvec-explore"

        def log_message(self, fmt, *args):  # quiet; errors go back to the client
            pass

        def _send(self, status: int, body: bytes, ctype: str):
            self.send_response(status)
            self.send_header("Content-Type", ctype)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("X-Content-Type-Options", "nosniff")
            self.send_header("Cache-Control", "no-store")
            self.end_headers()
            self.wfile.write(body)

        def _json(self, status: int, obj):
            self._send(status, json.dumps(obj).encode("utf-8"), "application/json")

        def _error(self, status: int, msg: str):
            self._json(status, {"error": msg})

        def do_GET(self):
            from urllib.parse import parse_qs, urlparse
            u = urlparse(self.path)
            try:
                if u.path in ASSETS:
                    name, ctype = ASSETS[u.path]
                    return self._send(200, (WEB / name).read_bytes(), ctype)
                if u.path == "/api/letters":
                    return self._json(200, ex.letters())
                if u.path == "/api/glyphs":
                    return self._json(200, ex.glyphs(parse_qs(u.query)))
                return self._error(404, f"no such page: {u.path}")
            except ApiError as e:
                return self._error(e.status, str(e))

        def do_POST(self):
            routes = {"/api/neighbors": ex.neighbors, "/api/start": ex.start,
                      "/api/upload": ex.upload}
            fn = routes.get(self.path)
            if fn is None:
                return self._error(404, f"no such endpoint: {self.path}")
            try:
                n = int(self.headers.get("Content-Length", ""))
            except ValueError:
                return self._error(411, "Content-Length required")
            if n > MAX_BODY:
                return self._error(413, f"body larger than {MAX_BODY} bytes")
            try:
                body = json.loads(self.rfile.read(n).decode("utf-8"),
                                  parse_constant=_no_constants)
            except (ValueError, UnicodeDecodeError) as e:
                return self._error(400, f"bad JSON ({str(e)[:80]})")
            if not isinstance(body, dict):
                return self._error(400, "the body must be a JSON object")
            try:
                return self._json(200, fn(body))
            except ApiError as e:
                return self._error(e.status, str(e))
            except Exception as e:  # never crash the server: report it
                return self._error(500, f"internal error: {type(e).__name__}")

        def do_PUT(self):
            self._error(405, "method not allowed")
        do_DELETE = do_PATCH = do_PUT
    return Handler


def _no_constants(name):
    raise ValueError(f"{name} is not a number")


def serve(lib, pred, host: str = "127.0.0.1", port: int = 8765) -> ThreadingHTTPServer:
    """Start the server (not yet serving: call ``serve_forever``)."""
    srv = ThreadingHTTPServer((host, port), make_handler(Explorer(lib, pred)))
    srv.daemon_threads = True
    return srv


__all__ = ["serve", "Explorer", "ApiError"]
