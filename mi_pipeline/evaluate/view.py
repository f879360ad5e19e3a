"""``mi-pipeline view RUN``: the report in the default browser, served from localhost so its 3D view can load the glb."""

from __future__ import annotations

import functools
import webbrowser
from http.server import SimpleHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path


class _QuietHandler(SimpleHTTPRequestHandler):
    """Serves files without a log line per request."""

    def log_message(self, format: str, *args: object) -> None:
        """Say nothing."""


def open_report(run_root: str | Path, port: int = 0) -> str:
    """Open RUN/report.html in the default browser and serve RUN on 127.0.0.1 until Ctrl-C; returns the URL.

    Browsers refuse a file:// page's requests for the glb, hence the local server. Without a
    browser the report's path is printed and returned. ValueError when there is no report.
    """
    run = Path(run_root).resolve()
    report = run / "report.html"
    if not report.is_file():
        raise ValueError(f"{report} is missing: run `mi-pipeline evaluate {run_root}` first")
    try:
        browser = webbrowser.get()
    except webbrowser.Error:
        print(f"view: no browser found; the report is {report}")
        return str(report)
    server = ThreadingHTTPServer(("127.0.0.1", port), functools.partial(_QuietHandler, directory=str(run)))
    url = f"http://127.0.0.1:{server.server_port}/report.html"
    browser.open(url)
    print(f"view: {url} (serving {run}; Ctrl-C to stop)", flush=True)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print("view: stopped")
    finally:
        server.server_close()
    return url
