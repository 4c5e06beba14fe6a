"""A bounded schemathesis run against the running API: no 5xx, every status and error body
as the OpenAPI schema documents it, schema-valid requests accepted, ``Allow`` as documented.

The run is bounded by examples per operation and by schemathesis' own time budget; the
assertions are on what it found, never on how long it took.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from app.server import start_servers
from app.session import Session

pytestmark = pytest.mark.filterwarnings("ignore::DeprecationWarning")

CHECKS = [
    "not_a_server_error",
    "status_code_conformance",  # ST103
    "response_schema_conformance",  # ST108
    "positive_data_acceptance",  # ST202
    "allow_header_conformance",  # ST205
]
# Operations whose refusals depend on the session's state or on rules across fields that a
# JSON schema cannot say: a 422 naming the field is the documented answer there.
STATEFUL_422 = {
    "PUT /api/params": "the three filter weights must sum to 1; some sizes must be odd",
    "PATCH /api/params": "as PUT",
    "POST /api/source": "a camera or file must open; replay: needs a recording of the folder",
    "POST /api/attend/{target_id}": "the target must be in the latest frame",
    "POST /api/attend-at": "a target must be at that pixel",
    "POST /api/recording/start": "not while recording",
    "POST /api/recordings/{rec_id}/rename": "the new id must be free",
    "GET /api/review": "only while reviewing a recording",
    "GET /api/review/compare": "only while reviewing a recording",
    "GET /api/review/compare.md": "only while reviewing a recording",
    "POST /api/head/home": "not while reviewing a recording",
    **{
        f"POST /api/review/{a}": "only while reviewing; ranges depend on the recording"
        for a in ("seek", "play", "pause", "step", "speed", "loop", "mode")
    },
}


def _config(path: Path) -> Path:
    lines = []
    for name in sorted(STATEFUL_422):
        lines += [
            "[[operations]]",
            f'include-name = "{name}"',
            'checks.positive_data_acceptance.expected-statuses = ["2xx", "404", "409", "422"]',
            "",
        ]
    path.write_text("\n".join(lines))
    return path


@pytest.fixture(scope="module")
def api_url(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("fuzz")
    session = Session("sim:A", realtime=True, presets_dir=tmp / "p", recordings_dir=tmp / "r")
    handle = start_servers(session, port=0, api_port=0)
    yield handle.api_url
    handle.stop()


def test_schemathesis_finds_no_server_error_and_no_schema_violation(api_url, tmp_path) -> None:
    report = tmp_path / "report.json"
    st = Path(sys.executable).with_name("st")
    cmd = [
        str(st),
        "--config-file",
        str(_config(tmp_path / "schemathesis.toml")),
        "--no-color",
        "run",
        f"{api_url}/openapi.json",
        "--checks",
        ",".join(CHECKS),
        "--phases",
        "examples,coverage,fuzzing",
        "--max-examples",
        "5",
        "--max-time",
        "60",  # a cap for a loaded machine (it generated 180 cases in 30 s on one)
        "--seed",
        "1",
        "--workers",
        "1",
        "--request-timeout",
        "10",
        # MJPEG and SSE never end by design
        "--exclude-path-regex",
        "^/api/(stream|events)",
        "--report",
        "json",
        "--report-json-path",
        str(report),
    ]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=180, cwd=tmp_path)
    assert report.is_file(), out.stdout[-3000:] + out.stderr[-3000:]
    data = json.loads(report.read_text())
    tail = out.stdout[-6000:]
    ops, cases = data["operations"], data["test_cases"]
    assert ops["tested"] == ops["selected"] >= 30, ops  # every operation but the streams
    assert ops["errored"] == 0 and cases["errored"] == 0, tail
    assert cases["generated"] >= 200, cases
    found = {f["code"]: f["operations"] for f in data["failures"]}
    assert found == {}, f"{found}\n{tail}"  # ST103, ST108, ST202, ST205, and no 5xx
    assert out.returncode == 0, tail
