"""A loopback ERDDAP of the tests' own (127.0.0.1), serving slices of the real whoi_406 reply.

``faults[dataset]`` lists the next bad answers for a dataset's tabledap request: ``500``, ``timeout``
(no answer for 1 s), ``truncate`` (half the announced body, then the connection closes) or ``slow``
(half the body, a 3 s pause, then the rest). Every handler stops by itself.
"""

from __future__ import annotations

import gzip
import threading
import time
from collections.abc import Iterator
from contextlib import contextmanager
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote_plus, urlparse

ASSETS = Path(__file__).resolve().parent / "real"
WHOI_GZ = ASSETS / "whoi_406-20160902T1700.csvp.gz"


def _real_slices(n: int, rows: int) -> dict[str, bytes]:
    lines = gzip.decompress(WHOI_GZ.read_bytes()).decode().splitlines(keepends=True)
    header, body = lines[0], lines[1:]
    return {f"glider_{i}": (header + "".join(body[i * rows : (i + 1) * rows])).encode() for i in range(n)}


class FakeErddap:
    """Answers allDatasets, info and tabledap requests; ``faults[dataset]`` lists the next bad answers."""

    def __init__(self, bodies: dict[str, bytes]) -> None:
        self.bodies = bodies
        self.faults: dict[str, list[str]] = {}
        self.hits: dict[str, int] = {}
        self.lock = threading.Lock()

    def catalogue(self) -> bytes:
        rows = [
            "datasetID,title,cdm_data_type,minLongitude (degrees_east),maxLongitude (degrees_east),"
            "minLatitude (degrees_north),maxLatitude (degrees_north),minTime (UTC),maxTime (UTC)"
        ]
        rows.append("allDatasets,all,Other,,,,,,")
        rows += [
            f"{d},glider {d},TrajectoryProfile,-72,-70,40,42,2016-09-02T00:00:00Z,2016-09-21T00:00:00Z"
            for d in self.bodies
        ]
        return ("\n".join(rows) + "\n").encode()

    @staticmethod
    def info() -> bytes:
        names = ["time", "latitude", "longitude", "pressure", "profile_id", "salinity", "temperature"]
        rows = ["Row Type,Variable Name,Attribute Name,Data Type,Value"]
        rows += [f"variable,{n},,double," for n in names]
        return ("\n".join(rows) + "\n").encode()

    def next_fault(self, dataset: str) -> str:
        with self.lock:
            self.hits[dataset] = self.hits.get(dataset, 0) + 1
            queue = self.faults.get(dataset, [])
            return queue.pop(0) if queue else "ok"


def _handler(fake: FakeErddap) -> type[BaseHTTPRequestHandler]:
    class Handler(BaseHTTPRequestHandler):
        def log_message(self, *args: object) -> None:
            pass

        def _send(self, body: bytes, declared: int | None = None) -> None:
            self.send_response(200)
            self.send_header("Content-Type", "text/csv")
            self.send_header("Content-Length", str(declared if declared is not None else len(body)))
            self.end_headers()
            self.wfile.write(body)

        def do_GET(self) -> None:  # noqa: N802 - http.server's name
            path = unquote_plus(urlparse(self.path).path)
            if path.endswith("/allDatasets.csvp"):
                return self._send(fake.catalogue())
            if path.endswith("/search/advanced.csv"):
                if "searchFor=glider_1" not in unquote_plus(self.path):
                    self.send_error(404, "Your query produced no matching results.")
                    return None
                return self._send(b"griddap,Subset,tabledap,Make A Graph,Title,Dataset ID\n,,x,,t,glider_1\n")
            if "/info/" in path:
                return self._send(fake.info())
            dataset = path.rsplit("/", 1)[-1].removesuffix(".csvp")
            body = fake.bodies.get(dataset)
            if body is None:
                self.send_error(404, "no such dataset")
                return None
            fault = fake.next_fault(dataset)
            if fault == "500":
                self.send_error(500, "Internal Server Error")
            elif fault == "timeout":
                time.sleep(1.0)
                self.close_connection = True
            elif fault == "slow":
                self.send_response(200)
                self.send_header("Content-Length", str(len(body)))
                self.end_headers()
                self.wfile.write(body[: len(body) // 2])
                self.wfile.flush()
                time.sleep(3.0)
                self.close_connection = True
            elif fault == "truncate":
                self._send(body[: len(body) // 2], declared=len(body))
                self.close_connection = True
            else:
                self._send(body)
            return None

    return Handler


@contextmanager
def serve_fake_erddap(datasets: int = 3, rows: int = 2500) -> Iterator[tuple[str, FakeErddap]]:
    """Run the server on a free loopback port; yields its ERDDAP base URL and the :class:`FakeErddap`."""
    fake = FakeErddap(_real_slices(datasets, rows))
    server = ThreadingHTTPServer(("127.0.0.1", 0), _handler(fake))
    server.daemon_threads = True
    thread = threading.Thread(target=server.serve_forever, kwargs={"poll_interval": 0.05}, daemon=True)
    thread.start()
    try:
        yield f"http://127.0.0.1:{server.server_address[1]}/erddap", fake
    finally:
        server.shutdown()
        server.server_close()
        thread.join(timeout=5)
