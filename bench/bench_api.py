"""Benchmark: the catalog API under 50 concurrent clients (issue 18).

Builds a catalog of ``--inspections`` (100) inspections x ``--findings`` (50) findings, each
with a thumbnail, serves it with ``anomap serve --workers`` (2: one per core; real uvicorn on
httptools + uvloop, loopback), and runs ``--clients`` (50) concurrent clients (one keep-alive
connection each, a lean HTTP/1.1 client on raw asyncio streams in ``--procs`` (1) client
process: httpx cost more CPU per request than the server, so it measured itself), each making
``--requests`` requests that alternate between listing a page of findings (with a filter) and
fetching a thumbnail. Meanwhile ``--writers`` clients (httpx) race status changes on the same
findings (GET, then POST with If-Match): every 200 must be in the audit log once, every 409
nowhere (no lost update). SQLite always; PostgreSQL beside it when ``--pg URL`` is given (a
fresh database on that server). Goal: p95 <= 100 ms, no error, no lost update.

    .venv/bin/python bench/bench_api.py [--pg postgresql+psycopg://USER@HOST/DB] [--workers 2]

prints one JSON object: per database p50/p95/max latency (all, and listing / thumbnails
apart), throughput, errors, lost updates, and the CPU time per request of the server and of
the clients (the load-independent figures; the server's counts its worker processes), and
ours beside the goal.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import multiprocessing
import os
import random
import secrets
import socket
import statistics
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any

import httpx
import psutil
from sqlalchemy import func, select

from anomap.catalog.db import open_catalog
from anomap.catalog.ingest import add_output
from anomap.catalog.models import AuditLog, Finding, Observation
from anomap.catalog.users import add_user, make_token
from anomap.io.findings import write_findings
from anomap.io.jsonfile import write_json

GOAL_P95_MS = 100.0
T0_NS = 1_767_225_600 * 10**9


def _record(fid: int, center: list[float]) -> dict[str, Any]:
    return {
        "id": fid,
        "kind": "alarm",
        "level": "alarm" if fid % 3 else "warning",
        "modalities": ["thermal"],
        "center": center,
        "extent": {
            "center": center,
            "axes": [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            "size_m": [0.2, 0.2, 0.1],
            "corners": [
                [center[0] + sx * 0.1, center[1] + sy * 0.1, center[2] + sz * 0.05]
                for sx in (-1, 1)
                for sy in (-1, 1)
                for sz in (-1, 1)
            ],
        },
        "peak": {"thermal": 60.0 + fid},
        "mean": {"thermal": 50.0},
        "unit": {"thermal": "degC"},
        "location": {"thermal": center},
        "peak_position": {"thermal": center},
        "peak_frame": {"thermal": 1},
        "points": {"thermal": 10},
        "views": {"thermal": 2},
        "frames": {"thermal": [1]},
        "point_count": 10,
        "area_m2": 0.01,
        "area_method": "hull",
        "low_confidence": False,
    }


def _output(root: Path, k: int, n: int) -> Path:
    out = root / f"i{k:03d}"
    (out / "thumbnails").mkdir(parents=True)
    findings = [_record(j + 1, [k * 10.0 + j, float(j % 7), 1.0]) for j in range(n)]
    write_findings(out, {"findings": findings, "reflections": []})
    write_json(
        out / "inspection.json",
        {
            "schema_version": 1,
            "recording": f"rec{k}",
            "rig": None,
            "recording_start_ns": T0_NS + k * 86_400 * 10**9,
            "recording_end_ns": T0_NS + k * 86_400 * 10**9 + 10**9,
            "anomap_version": "bench",
            "ran_utc": "2026-02-01T00:00:00Z",
            "findings": n,
        },
    )
    for f in findings:
        (out / "thumbnails" / f"finding_{f['id']}.png").write_bytes(
            b"\x89PNG" + secrets.token_bytes(2048)
        )
    return out


def build(db: str, store: Path, work: Path, inspections: int, findings: int) -> dict[str, Any]:
    t = time.perf_counter()
    with open_catalog(db, store_dir=store) as c:
        for k in range(inspections):
            add_output(c, _output(work, k, findings), site="bench")
        add_user(c, "bench", role="admin")
        token = make_token(c, "bench")[0]
        with c.sessions() as s:
            thumbs = [
                t["sha256"]
                for th in s.scalars(select(Observation.thumbnails).limit(2000))
                for t in th.get("files", [])
            ]
            ids = list(s.scalars(select(Finding.id).order_by(Finding.id)))
    return {"token": token, "thumbs": thumbs, "ids": ids, "build_s": time.perf_counter() - t}


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


class _Conn:
    """A lean HTTP/1.1 keep-alive connection (raw asyncio streams): one GET at a time, the
    status line, the headers and a Content-Length body; the load loop's client, so that the
    measurement is of the server, not of the client (httpx costs more CPU per request than
    the server does)."""

    def __init__(self, host: str, port: int, token: str) -> None:
        self.host, self.port = host, port
        self.head = f"Host: {host}:{port}\r\nAuthorization: Bearer {token}\r\n"
        self.reader: asyncio.StreamReader | None = None
        self.writer: asyncio.StreamWriter | None = None

    async def get(self, path: str) -> int:
        if self.writer is None or self.reader is None:
            self.reader, self.writer = await asyncio.open_connection(self.host, self.port)
        self.writer.write(f"GET {path} HTTP/1.1\r\n{self.head}\r\n".encode())
        lines = (await self.reader.readuntil(b"\r\n\r\n")).split(b"\r\n")
        status = int(lines[0].split(b" ", 2)[1])
        length, close = 0, False
        for line in lines[1:]:
            name, _, value = line.partition(b":")
            name = name.strip().lower()
            if name == b"content-length":
                length = int(value)
            elif name == b"connection" and value.strip().lower() == b"close":
                close = True
        if length:
            await self.reader.readexactly(length)
        if close:
            await self.close()
        return status

    async def close(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.reader = self.writer = None


async def _reader(
    conn: _Conn,
    n: int,
    thumbs: list[str],
    out: list[tuple[str, float]],
    errors: list[str],
) -> None:
    rng = random.Random()
    for k in range(n):
        if k % 2 == 0:
            url = f"/api/findings?limit=50&offset={rng.randrange(0, 4950)}&kind=alarm"
            kind = "list"
        else:
            url = f"/api/blobs/{rng.choice(thumbs)}"
            kind = "thumbnail"
        t = time.perf_counter()
        try:
            status = await conn.get(url)
            if status != 200:
                errors.append(f"{url}: {status}")
        except (OSError, asyncio.IncompleteReadError, ValueError) as err:
            errors.append(f"{url}: {type(err).__name__}")
            await conn.close()
        out.append((kind, (time.perf_counter() - t) * 1000))


async def _writer(
    client: httpx.AsyncClient, ids: list[int], wins: dict[int, int], lost: list[str]
) -> None:
    for fid in ids:
        r = await client.get(f"/api/findings/{fid}")
        etag = r.headers.get("ETag", '"0"')
        w = await client.post(
            f"/api/findings/{fid}/status",
            json={"status": "acknowledged"},
            headers={"If-Match": etag},
        )
        if w.status_code == 200:
            wins[fid] = wins.get(fid, 0) + 1
        elif w.status_code != 409:
            lost.append(f"F{fid}: {w.status_code}")


async def _readers(
    url: str, token: str, thumbs: list[str], clients: int, requests: int
) -> tuple[list[tuple[str, float]], list[str], float]:
    """``clients`` concurrent keep-alive connections (bounded: one each), warmed up first."""
    host, _, port = url.removeprefix("http://").partition(":")
    conns = [_Conn(host, int(port), token) for _ in range(clients)]
    try:
        await asyncio.gather(*(_reader(c, 4, thumbs, [], []) for c in conns))
        lat: list[tuple[str, float]] = []
        errors: list[str] = []
        t = time.perf_counter()
        await asyncio.gather(*(_reader(c, requests, thumbs, lat, errors) for c in conns))
        return lat, errors, time.perf_counter() - t
    finally:
        for c in conns:
            await c.close()


def _reader_process(
    url: str, token: str, thumbs: list[str], clients: int, requests: int
) -> tuple[list[tuple[str, float]], list[str], float, float]:
    """One client process: (latencies, errors, wall s, its CPU s)."""
    cpu = time.process_time()
    lat, errors, wall = asyncio.run(_readers(url, token, thumbs, clients, requests))
    return lat, errors, wall, time.process_time() - cpu


async def _writers(
    url: str, token: str, race: list[int], writers: int
) -> tuple[dict[int, int], list[str]]:
    headers = {"Authorization": f"Bearer {token}"}
    wins: dict[int, int] = {}
    lost: list[str] = []
    async with httpx.AsyncClient(base_url=url, headers=headers, timeout=60) as client:
        await asyncio.gather(*(_writer(client, race, wins, lost) for _ in range(writers)))
    return wins, lost


def load(url: str, token: str, data: dict[str, Any], args: argparse.Namespace) -> dict[str, Any]:
    """``args.clients`` readers spread over ``args.procs`` client processes (an asyncio loop
    with httpx each), and ``args.writers`` racing status changes beside them."""
    race = data["ids"][:20]
    share = [
        args.clients // args.procs + (k < args.clients % args.procs) for k in range(args.procs)
    ]
    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(args.procs, mp_context=ctx) as pool:
        futures = [
            pool.submit(_reader_process, url, token, data["thumbs"], n, args.requests)
            for n in share
        ]
        wins, lost = asyncio.run(_writers(url, token, race, args.writers))
        parts = [f.result() for f in futures]
    samples = [x for p in parts for x in p[0]]
    lat = sorted(ms for _, ms in samples)
    by_kind = {k: sorted(ms for kk, ms in samples if kk == k) for k in ("list", "thumbnail")}
    errors = [e for p in parts for e in p[1]]
    wall = max(p[2] for p in parts)
    return {
        "requests": len(lat),
        "errors": len(errors),
        "error_examples": errors[:5],
        "p50_ms": round(statistics.median(lat), 1),
        "p95_ms": round(lat[int(0.95 * (len(lat) - 1))], 1),
        "goal_p95_ms": GOAL_P95_MS,
        "max_ms": round(lat[-1], 1),
        **{
            f"{k}_p50_p95_ms": [
                round(statistics.median(v), 1),
                round(v[int(0.95 * (len(v) - 1))], 1),
            ]
            for k, v in by_kind.items()
            if v
        },
        "throughput_rps": round(len(lat) / wall, 1),
        "client_processes": args.procs,
        "client_cpu_s": round(sum(p[3] for p in parts), 2),
        "race_findings": len(race),
        "race_wins": wins,
        "race_unexpected": lost,
    }


def run_db(db: str, args: argparse.Namespace, work: Path) -> dict[str, Any]:
    store = work / "store"
    data = build(db, store, work / "outputs", args.inspections, args.findings)
    port = _port()
    env = {**os.environ, "ANOMAP_STORE": str(store)}
    anomap = Path(sys.executable).with_name("anomap")
    log = (work / "server.log").open("wb")
    proc = subprocess.Popen(
        [str(anomap), "serve", "--db", db, "--port", str(port), "--workers", str(args.workers)],
        env=env,
        stdout=log,
        stderr=subprocess.STDOUT,
    )
    url = f"http://127.0.0.1:{port}"
    try:
        for _ in range(600):
            try:
                if httpx.get(url + "/openapi.json", timeout=1).status_code == 200:
                    break
            except httpx.HTTPError:
                time.sleep(0.1)
        server = psutil.Process(proc.pid)
        for _ in range(100):  # the worker processes are up once each answers
            if len(server.children()) >= (args.workers if args.workers > 1 else 0):
                break
            time.sleep(0.1)
        procs = [server, *server.children(recursive=True)]
        cpu0 = _cpu(procs)
        res = load(url, data["token"], data, args)
        cpu1 = _cpu(procs)
        served = res["requests"] + 2 * len(data["ids"][:20]) * args.writers + 4 * args.clients
        server_cpu = cpu1 - cpu0
        # load-independent figures: CPU time per request of the server and of the clients
        res["server_cpu_ms_per_request"] = round(1000 * server_cpu / served, 2)
        res["client_cpu_ms_per_request"] = round(1000 * res.pop("client_cpu_s") / served, 2)
        res["server_workers"] = args.workers
        res["load_average_1min"] = round(os.getloadavg()[0], 1)
    finally:
        proc.terminate()
        proc.wait(timeout=30)
        log.close()
    with open_catalog(db, store_dir=store) as c, c.sessions() as s:
        audited = dict(
            s.execute(
                select(AuditLog.finding_id, func.count())
                .where(
                    AuditLog.from_status.is_not(None), AuditLog.from_status != AuditLog.to_status
                )
                .group_by(AuditLog.finding_id)
            ).all()
        )
        n_find = s.scalar(select(func.count()).select_from(Finding))
    wins = res.pop("race_wins")
    res["lost_updates"] = sum(1 for fid, n in wins.items() if audited.get(fid, 0) != n) + len(
        [f for f in audited if f not in wins]
    )
    res["race_changes_won"] = sum(wins.values())
    res["findings_in_catalog"] = n_find
    res["build_s"] = round(data["build_s"], 1)
    res["goal_met"] = (
        res["p95_ms"] <= GOAL_P95_MS and res["errors"] == 0 and res["lost_updates"] == 0
    )
    return res


def _cpu(procs: list[psutil.Process]) -> float:
    """User + system CPU seconds of the server's processes (its workers too)."""
    return sum(t.user + t.system for t in (p.cpu_times() for p in procs))


def _pg_db(url: str) -> tuple[str, str, str]:
    import psycopg
    from sqlalchemy.engine import make_url

    base = make_url(url)
    name = f"anomap_bench_{secrets.token_hex(4)}"
    admin = base.set(drivername="postgresql").render_as_string(hide_password=False)
    with psycopg.connect(admin, autocommit=True) as conn:
        conn.execute(f'CREATE DATABASE "{name}"')
    return base.set(database=name).render_as_string(hide_password=False), admin, name


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pg", help="a PostgreSQL server URL (a fresh database is made on it)")
    p.add_argument("--inspections", type=int, default=100)
    p.add_argument("--findings", type=int, default=50)
    p.add_argument("--clients", type=int, default=50)
    p.add_argument("--requests", type=int, default=40, help="per client")
    p.add_argument("--writers", type=int, default=4, help="clients racing status changes")
    p.add_argument("--procs", type=int, default=1, help="client processes the readers share")
    p.add_argument("--workers", type=int, default=2, help="server processes (anomap serve)")
    args = p.parse_args()
    out: dict[str, Any] = {
        "bench": "api",
        "inspections": args.inspections,
        "findings_per_inspection": args.findings,
        "clients": args.clients,
        "cpus": os.cpu_count(),
        "goal_p95_ms": GOAL_P95_MS,
    }
    with tempfile.TemporaryDirectory(prefix="anomap-bench-api-") as tmp:
        work = Path(tmp)
        out["sqlite"] = run_db(
            f"sqlite:///{work / 'sqlite' / 'bench.db'}", args, _mk(work / "sqlite")
        )
        if args.pg:
            import psycopg

            db, admin, name = _pg_db(args.pg)
            try:
                out["postgresql"] = run_db(db, args, _mk(work / "pg"))
            finally:
                with psycopg.connect(admin, autocommit=True) as conn:
                    conn.execute(f'DROP DATABASE IF EXISTS "{name}" WITH (FORCE)')
        else:
            out["postgresql"] = None
    print(json.dumps(out, indent=2))


def _mk(path: Path) -> Path:
    path.mkdir(parents=True)
    return path


if __name__ == "__main__":
    main()
