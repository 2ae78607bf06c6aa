"""A real server (``anomap serve`` in a subprocess on a loopback port): killed mid-upload, the
catalog is as before; started again, the same upload lands. With ``--workers 2`` every
process serves the same catalog, auth and ETag checks included."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest
from sqlalchemy import func, select
from tests.api.conftest import build
from tests.api.test_upload import zip_folder
from tests.catalog.helpers import alarm, make_output

from anomap.catalog.db import open_catalog
from anomap.catalog.models import Blob, Inspection
from anomap.errors import InputError
from anomap.jobs.serve import check_serve

ANOMAP = Path(sys.executable).with_name("anomap")


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class Server:
    def __init__(self, db: str, store: Path, log: Path, workers: int = 1) -> None:
        self.port = free_port()
        self.url = f"http://127.0.0.1:{self.port}"
        env = {**os.environ, "ANOMAP_STORE": str(store)}
        self.log = log.open("ab")
        self.proc = subprocess.Popen(
            [str(ANOMAP), "serve", "--db", db, "--port", str(self.port)]
            + (["--workers", str(workers)] if workers > 1 else []),
            env=env,
            stdout=self.log,
            stderr=subprocess.STDOUT,
        )
        for _ in range(600):
            if self.proc.poll() is not None:
                pytest.fail(f"the server exited: {log.read_text()[-2000:]}")
            try:
                if httpx.get(self.url + "/openapi.json", timeout=1).status_code == 200:
                    return
            except httpx.HTTPError:
                pass
            time.sleep(0.1)
        pytest.fail("the server did not start")

    def kill(self) -> None:
        self.proc.send_signal(signal.SIGKILL)
        self.proc.wait(timeout=30)
        self.log.close()

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                self.proc.kill()
        self.log.close()


@pytest.fixture
def served(db_url: str, tmp_path: Path) -> Iterator[tuple[str, Path, dict[str, str]]]:
    store, tokens = build(db_url, tmp_path)
    yield db_url, store, tokens


def _state(db: str, store: Path) -> tuple[int, list[str], list[str]]:
    with open_catalog(db, store_dir=store) as c, c.sessions() as s:
        n = int(s.scalar(select(func.count()).select_from(Inspection)) or 0)
        blobs = sorted(s.scalars(select(Blob.sha256)))
    files = sorted(p.name for p in store.rglob("*") if p.is_file() and "tmp" not in p.parts)
    return n, blobs, files


def test_killed_mid_upload_leaves_the_catalog_as_before(
    served: tuple[str, Path, dict[str, str]], tmp_path: Path
) -> None:
    db, store, tokens = served
    out = make_output(tmp_path / "new", "a5", [alarm(1, [4.0, 4.0, 1.0])], day=40)
    (out / "map.ply").write_bytes(os.urandom(3_000_000))  # an upload that takes a while
    data = zip_folder(out)
    before = _state(db, store)
    server = Server(db, store, tmp_path / "server.log")
    try:
        boundary = "anomapboundary"
        head = (
            f'--{boundary}\r\nContent-Disposition: form-data; name="file"; filename="a5.zip"\r\n'
            "Content-Type: application/zip\r\n\r\n"
        ).encode()
        tail = f"\r\n--{boundary}--\r\n".encode()
        body = head + data + tail
        request = (
            f"POST /api/uploads?site=a HTTP/1.1\r\nHost: 127.0.0.1\r\n"
            f"Authorization: Bearer {tokens['ivo']}\r\n"
            f"Content-Type: multipart/form-data; boundary={boundary}\r\n"
            f"Content-Length: {len(body)}\r\n\r\n"
        ).encode()
        with socket.create_connection(("127.0.0.1", server.port)) as sock:
            sock.sendall(request + body[: len(body) // 2])
            time.sleep(0.5)  # the server is reading the body
            server.kill()
    finally:
        server.stop()
    assert _state(db, store) == before
    # the catalog still works: started again, the whole upload lands
    server = Server(db, store, tmp_path / "server.log")
    try:
        r = httpx.post(
            server.url + "/api/uploads?site=a",
            files={"file": ("a5.zip", data)},
            headers={"Authorization": f"Bearer {tokens['ivo']}"},
            timeout=60,
        )
        assert r.status_code == 201, r.text
        assert r.json()["added"]
    finally:
        server.stop()
    n, _, _ = _state(db, store)
    assert n == before[0] + 1


def test_two_workers_serve_one_catalog(
    served: tuple[str, Path, dict[str, str]], tmp_path: Path
) -> None:
    db, store, tokens = served
    server = Server(db, store, tmp_path / "server.log", workers=2)
    try:
        with httpx.Client(base_url=server.url, timeout=30) as client:
            auth = {"Authorization": f"Bearer {tokens['ivo']}"}
            assert client.get("/api/findings").status_code == 401
            for _ in range(10):  # new connections: both workers answer
                with httpx.Client(base_url=server.url, timeout=30) as fresh:
                    assert fresh.get("/api/me", headers=auth).json()["name"] == "ivo"
            fid = client.get("/api/findings", headers=auth).json()["findings"][0]["id"]
            etag = client.get(f"/api/findings/{fid}", headers=auth).headers["ETag"]
            body = {"status": "acknowledged"}
            first = client.post(
                f"/api/findings/{fid}/status", json=body, headers={**auth, "If-Match": etag}
            )
            again = client.post(
                f"/api/findings/{fid}/status", json=body, headers={**auth, "If-Match": etag}
            )
            assert (first.status_code, again.status_code) == (200, 409)
            # a session cookie made by one worker is good in every worker
            login = client.post("/api/login", json={"name": "vic", "password": "vic-secret-1"})
            assert login.status_code == 200
            cookies = dict(login.cookies)
            for _ in range(10):
                with httpx.Client(base_url=server.url, timeout=30, cookies=cookies) as fresh:
                    assert fresh.get("/api/me").json()["name"] == "vic"
    finally:
        server.stop()


@pytest.mark.parametrize("workers", [0, 65])
def test_workers_out_of_range(workers: int) -> None:
    with pytest.raises(InputError, match="--workers"):
        check_serve("127.0.0.1", 8000, workers)
