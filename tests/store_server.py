"""A local S3 server for the tests and the benchmark: ``moto`` in server mode, in a subprocess
on a free port, recording every request it serves (``MOTO_ENABLE_RECORDING``: method, URL and
headers, whose ``Authorization`` names the access key that signed it)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import dataclass
from pathlib import Path

#: the secret of every test credential: it must never appear in a report, the catalog, a log
#: or a task graph
SECRET = "relayid-test-secret-9f3c2a7e"
REGION = "us-east-1"


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


@dataclass
class S3Server:
    endpoint: str
    proc: subprocess.Popen[bytes]
    recording: Path

    def env(self, key_id: str) -> dict[str, str]:
        """The environment of a process that signs its requests with ``key_id``."""
        return {
            "AWS_ENDPOINT_URL": self.endpoint,
            "AWS_ACCESS_KEY_ID": key_id,
            "AWS_SECRET_ACCESS_KEY": SECRET,
            "AWS_DEFAULT_REGION": REGION,
        }

    def requests(self) -> list[dict]:
        """Every request served since the last :meth:`reset` (method, url, headers)."""
        try:
            text = self.recording.read_text()
        except FileNotFoundError:
            return []
        return [json.loads(line) for line in text.splitlines() if line.strip()]

    def reset(self) -> None:
        urllib.request.urlopen(
            urllib.request.Request(self.endpoint + "/moto-api/recorder/reset-recording", b"")
        ).read()

    def stop(self) -> None:
        self.proc.terminate()
        try:
            self.proc.wait(10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def start_s3_server(workdir: Path, *, record: bool = True) -> S3Server:
    """Start ``python -m moto.server`` on a free port; returns once it answers.  ``record``:
    log every request (:meth:`S3Server.requests`)."""
    port = _free_port()
    rec = workdir / "moto-recording.jsonl"
    env = {**os.environ, "MOTO_RECORDER_FILEPATH": str(rec)}
    if record:
        env["MOTO_ENABLE_RECORDING"] = "true"
    log = open(workdir / "moto-server.log", "wb")  # noqa: SIM115 - the server's lifetime
    proc = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
    )
    endpoint = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while True:
        try:
            urllib.request.urlopen(endpoint + "/moto-api/", timeout=1).read()
            break
        except OSError as err:
            if proc.poll() is not None or time.monotonic() > deadline:
                proc.kill()
                why = f"moto server did not start (see {workdir / 'moto-server.log'})"
                raise RuntimeError(why) from err
            time.sleep(0.1)
    return S3Server(endpoint, proc, rec)


def get_objects(requests: list[dict], key_id: str, bucket: str) -> list[dict]:
    """The GET requests on objects of ``bucket`` signed with ``key_id`` (reads of bytes; a
    listing is a GET on the bucket itself, with ``list-type`` in its query)."""
    out = []
    for r in requests:
        if r.get("method") != "GET":
            continue
        url = r.get("url", "")
        path = url.split("://", 1)[-1].split("/", 1)[-1].split("?", 1)[0]
        if not path.startswith(bucket + "/") or path == bucket + "/":
            continue
        auth = {k.lower(): v for k, v in (r.get("headers") or {}).items()}.get("authorization", "")
        if f"Credential={key_id}/" in auth:
            out.append(r)
    return out
