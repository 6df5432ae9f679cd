"""The page server: the page, the web viewer's files and a JSON API, on 127.0.0.1 only.

Every request needs the server's token, as Jupyter does: ``/?token=T`` for the page, then
``/T/...`` for everything the page loads (the web viewer fetches its WebAssembly relative to
its own URL, so the token is part of the path), or an ``X-Token`` header. Without it: 403.

Routes (under ``/TOKEN``):

* ``GET /static/NAME``: the page's JavaScript and CSS;
* ``GET /viewer/widget.js``, ``/viewer/re_viewer_bg.wasm``: the web viewer;
* ``GET /api/state?page=ID``: the page's state (``controller.AnnotatePage.state``);
* ``GET /api/strip``: the editing strip's rows (``strip.StripData.payload``; 404 until the
  session is ready);
* ``GET /api/mel.png``: the strip's whole-bag mel image;
* ``POST /api/action?page=ID``: a JSON action (``controller.AnnotatePage.act``).

With a dataset (``annotate DIR``: :attr:`AnnotateServer.dataset`), ``/?token=T`` is the
dataset page (``static/dataset.html``), ``/T/bag`` the open bag's editing page (the page
above, with a bar back to the dataset and to the next and previous bag), and
``/T/dataset/api/NAME`` the dataset's JSON API (``commands.annotate_dataset.DatasetRun``).
"""

from __future__ import annotations

import hmac
import json
import secrets
import shutil
import threading
from collections.abc import Mapping
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any, Protocol
from urllib.parse import parse_qs, urlsplit

from contact_viewer.annotate.assets import PAGE_DIR, PAGE_FILES
from contact_viewer.annotate.controller import ActionError, AnnotatePage, page_keys
from contact_viewer.viewer.process import LOOPBACK, port_error

#: Content types of the files served.
_TYPES = {".js": "text/javascript; charset=utf-8", ".css": "text/css; charset=utf-8",
          ".html": "text/html; charset=utf-8", ".wasm": "application/wasm"}
#: The dataset page's own files.
_DATASET_FILES = ("dataset.js", "dataset.css", "bag_bar.js", "dataset_open.js")
#: Largest action body accepted, bytes.
_MAX_BODY = 64 * 1024


class DatasetApi(Protocol):
    """The dataset page's API (``commands.annotate_dataset.DatasetRun``)."""

    def get(self, parts: list[str], query: dict[str, str]) -> tuple[int, Any]: ...

    def post(self, parts: list[str], body: dict[str, Any]) -> tuple[int, Any]: ...


class AnnotateServer:
    """The page server for one :class:`AnnotatePage`.

    Args:
        page: the state and actions served.
        viewer_dir: the folder of ``widget.js`` and ``re_viewer_bg.wasm``.
        grpc_url: the recording's gRPC proxy URL the viewer reads
            (``rerun+http://127.0.0.1:PORT/proxy``); may be set until :meth:`start` (the
            recording's server allows this page's origin, known once its port is bound).
        port: the port (0: a free one).
        token: the token (None: a new random one).

    Raises:
        ViewerError: the port cannot be bound.
    """

    host = LOOPBACK

    def __init__(self, page: AnnotatePage, viewer_dir: Path, grpc_url: str = "", *,
                 port: int = 0, token: str | None = None) -> None:
        self.page = page
        self.viewer_dir = Path(viewer_dir)
        self.grpc_url = grpc_url
        #: The dataset served (``annotate DIR``), or None for one bag.
        self.dataset: DatasetApi | None = None
        self.token = token or secrets.token_urlsafe(24)
        handler = type("Handler", (_Handler,), {"app": self})
        try:
            self.httpd = ThreadingHTTPServer((self.host, port), handler)
        except OSError as err:  # bound here and held: no check can be outrun
            raise port_error(self.host, port, "page", err) from err
        self.httpd.daemon_threads = True
        self.port = int(self.httpd.server_address[1])
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address, token included."""
        return f"http://{self.host}:{self.port}/?token={self.token}"

    def start(self) -> AnnotateServer:
        """Serve in a background thread."""
        self._thread = threading.Thread(target=self.httpd.serve_forever,
                                        kwargs={"poll_interval": 0.2}, daemon=True,
                                        name="annotate-http")
        self._thread.start()
        return self

    def close(self) -> None:
        """Stop serving (open requests end with the process)."""
        if self._thread is not None:
            self.httpd.shutdown()
            self._thread.join(timeout=5.0)
            self._thread = None
        self.httpd.server_close()

    def check_token(self, value: str | None) -> bool:
        return value is not None and hmac.compare_digest(value.encode(), self.token.encode())

    def index_html(self, name: str = "index.html") -> bytes:
        config = {"token": self.token, "grpc_url": self.grpc_url, "base": f"/{self.token}",
                  "dataset": self.dataset is not None, "keys": page_keys()}
        html = (PAGE_DIR / name).read_text(encoding="utf-8")
        html = html.replace("__BASE__", f"/{self.token}")
        if self.dataset is not None and name == "index.html":  # the bar to the dataset
            html = html.replace("</body>", f'<script type="module" src="/{self.token}'
                                '/static/bag_bar.js"></script>\n</body>', 1)
        return html.replace("__CONFIG__", json.dumps(config).replace("</", "<\\/")).encode()


class _Handler(BaseHTTPRequestHandler):
    app: AnnotateServer
    server_version = "contact-viewer-annotate"
    protocol_version = "HTTP/1.1"

    def log_message(self, format: str, *args: Any) -> None:  # quiet: the terminal is the user's
        return

    # -- dispatch -------------------------------------------------------------------------

    def do_GET(self) -> None:
        parts, query = self._route()
        if parts is None:
            return
        dataset = self.app.dataset
        if parts == []:
            page = "index.html" if dataset is None else "dataset.html"
            self._send(HTTPStatus.OK, self.app.index_html(page), _TYPES[".html"])
        elif dataset is not None and parts == ["bag"]:
            self._send(HTTPStatus.OK, self.app.index_html(), _TYPES[".html"])
        elif dataset is not None and parts[:2] == ["dataset", "api"]:
            status, value = dataset.get(parts[2:], query)
            self._json(HTTPStatus(status), value)
        elif len(parts) == 2 and parts[0] == "static" and parts[1] in _DATASET_FILES:
            self._file(PAGE_DIR / parts[1])
        elif parts == ["api", "state"]:
            self._json(HTTPStatus.OK, self.app.page.state(query.get("page", "")))
        elif parts == ["api", "strip"]:
            strip = self.app.page.strip()
            if strip is None:
                self._json(HTTPStatus.NOT_FOUND, {"message": "no strip yet: " +
                                                  self.app.page.last_message})
            else:
                self._json(HTTPStatus.OK, strip)
        elif parts == ["api", "mel.png"]:
            png = self.app.page.mel_png()
            if png:
                self._send(HTTPStatus.OK, png, "image/png")
            else:
                self._send(HTTPStatus.NOT_FOUND, b"no spectrogram\n", "text/plain")
        elif len(parts) == 2 and parts[0] == "static" and parts[1] in PAGE_FILES:
            self._file(PAGE_DIR / parts[1])
        elif len(parts) == 2 and parts[0] == "viewer" and parts[1] in (
                "widget.js", "re_viewer_bg.wasm"):
            self._file(self.app.viewer_dir / parts[1], cache=True)
        else:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")

    def do_POST(self) -> None:
        parts, query = self._route()
        if parts is None:
            return
        dataset = self.app.dataset
        to_dataset = dataset is not None and parts[:2] == ["dataset", "api"]
        if parts != ["api", "action"] and not to_dataset:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
            return
        length = int(self.headers.get("Content-Length") or 0)
        if length > _MAX_BODY:
            self._json(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, {"ok": False, "message": "too large"})
            return
        if to_dataset and dataset is not None:
            try:
                body = json.loads(self.rfile.read(length) or b"{}")
            except ValueError:
                body = None
            if not isinstance(body, dict):
                self._json(HTTPStatus.BAD_REQUEST, {"ok": False,
                                                    "message": "a request is a JSON object"})
                return
            status, value = dataset.post(parts[2:], body)
            self._json(HTTPStatus(status), value)
            return
        try:
            action = json.loads(self.rfile.read(length) or b"{}")
            if not isinstance(action, dict):
                raise ActionError("an action is a JSON object")
            self._json(HTTPStatus.OK, self.app.page.act(query.get("page", ""), action))
        except (ValueError, ActionError) as err:
            self._json(HTTPStatus.CONFLICT if "read-only" in str(err) else HTTPStatus.BAD_REQUEST,
                       {"ok": False, "message": str(err),
                        "state": self.app.page.state(query.get("page", ""))})

    # -- helpers --------------------------------------------------------------------------

    def _route(self) -> tuple[list[str] | None, dict[str, str]]:
        """The path's parts after the token, and the query; None after refusing."""
        split = urlsplit(self.path)
        query = {k: v[-1] for k, v in parse_qs(split.query).items()}
        parts = [p for p in split.path.split("/") if p]
        if parts == [] and self.app.check_token(query.get("token")):
            return [], query
        if parts and self.app.check_token(parts[0]):
            return parts[1:], query
        if self.app.check_token(self.headers.get("X-Token")):
            return parts, query
        self._send(HTTPStatus.FORBIDDEN, b"forbidden: open the URL with its token, as printed "
                   b"by contact-viewer annotate\n", "text/plain")
        return None, query

    def _send(self, status: HTTPStatus, body: bytes, content_type: str,
              headers: Mapping[str, str] | None = None) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        for key, value in (headers or {}).items():
            self.send_header(key, value)
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: HTTPStatus, value: Any) -> None:
        self._send(status, json.dumps(value).encode(), "application/json")

    def _file(self, path: Path, *, cache: bool = False) -> None:
        try:
            size = path.stat().st_size
            with path.open("rb") as f:
                self.send_response(HTTPStatus.OK)
                self.send_header("Content-Type", _TYPES.get(path.suffix, "application/octet-stream"))
                self.send_header("Content-Length", str(size))
                self.send_header("Cache-Control", "max-age=3600" if cache else "no-store")
                self.end_headers()
                shutil.copyfileobj(f, self.wfile, 1 << 20)
        except (BrokenPipeError, ConnectionResetError):
            return
        except OSError:
            self._send(HTTPStatus.NOT_FOUND, b"not found\n", "text/plain")
