"""The optional LLM backend against a local OpenAI-compatible endpoint (stdlib http.server on
127.0.0.1): a good answer is used; a malformed or schema-violating answer, a slow answer beyond
the timeout, an HTTP 500 or an unreachable endpoint fall back to the embedded parser, with the reason."""

from __future__ import annotations

import json
import socket
import threading
import time
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest
from pydantic import ValidationError

from mapg_robot.config.orchestrator import LlmConfig, OrchestratorConfig
from mapg_robot.grounding.orchestrator import Orchestrator, ParseError
from mapg_robot.grounding.orchestrator.llm import system_prompt

TEXT = "go two meters to the right of the fridge"
GOOD = {"query": TEXT, "type": "object_to_world", "clauses": [{
    "predicate": "right_of", "anchor": {"text": "the fridge", "head": "Refrigerator", "attributes": ["white"],
                                        "relations": []},
    "anchor2": None, "distance_m": 2.0, "frame": "auto", "hedged": False}]}


def _bad(**change: object) -> str:
    doc = json.loads(json.dumps(GOOD))
    doc["clauses"][0].update(change)
    return json.dumps(doc)


ANSWERS = {
    "good": json.dumps(GOOD),
    "fenced": "```json\n" + json.dumps(GOOD) + "\n```",
    "malformed": '{"type": "object_to_world", "clauses": [',
    "prose": "Sure! The robot should go right of the fridge.",
    "synonym": _bad(predicate="next_to"),
    "negative": _bad(distance_m=-1.0),
    "nan": _bad(distance_m=float("nan")),
    "string_distance": _bad(distance_m="2 m"),
    "empty_head": _bad(anchor={"text": "", "head": " ", "attributes": [], "relations": []}),
    "between_one_anchor": _bad(predicate="between"),
    "bad_frame": _bad(frame="egocentric"),
    "no_clauses": json.dumps({"type": "object_to_world", "clauses": []}),
}


class _Handler(BaseHTTPRequestHandler):
    def do_POST(self) -> None:  # noqa: N802
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.server.requests.append((self.path, dict(self.headers), body))  # type: ignore[attr-defined]
        mode = self.server.mode  # type: ignore[attr-defined]
        if mode == "500":
            self.send_error(500, "model crashed")
            return
        if mode == "slow":
            time.sleep(1.5)
        if mode == "not_chat":
            data = b'{"result": "ok"}'
        else:
            content = ANSWERS.get(mode, ANSWERS["good"])
            data = json.dumps({"id": "c1", "object": "chat.completion", "model": body.get("model"),
                               "choices": [{"index": 0, "finish_reason": "stop",
                                            "message": {"role": "assistant", "content": content}}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        try:
            self.wfile.write(data)
        except OSError:
            pass

    def log_message(self, *args: object) -> None:
        pass


@pytest.fixture(scope="module")
def _server():
    srv = ThreadingHTTPServer(("127.0.0.1", 0), _Handler)
    srv.daemon_threads = True
    th = threading.Thread(target=srv.serve_forever, kwargs={"poll_interval": 0.02}, daemon=True)
    th.start()
    yield srv
    srv.shutdown()
    srv.server_close()


@pytest.fixture
def server(_server):
    _server.mode = "good"
    _server.requests = []
    return _server


def _orch(srv, **llm: object) -> Orchestrator:
    base = f"http://127.0.0.1:{srv.server_address[1]}/v1"
    return Orchestrator(OrchestratorConfig(backend="llm", llm=LlmConfig(base_url=base, model="test-model",
                                                                        **llm)))  # type: ignore[arg-type]


def test_good_answer_is_used(server) -> None:
    orch = _orch(server)
    res = orch.parse_detailed(TEXT)
    assert res.backend == "llm" and res.fallback_reason is None and orch.last_fallback_reason is None
    c = res.query.clauses[0]
    assert (c.predicate, c.anchor.head, c.anchor.attributes, c.distance_m) == ("right_of", "refrigerator",
                                                                               ["white"], 2.0)
    assert res.query.query == TEXT
    path, headers, body = server.requests[0]
    assert path == "/v1/chat/completions"
    assert body["model"] == "test-model" and body["response_format"] == {"type": "json_object"}
    assert body["messages"][0]["role"] == "system" and body["messages"][1] == {"role": "user", "content": TEXT}
    assert "Authorization" not in headers


def test_fenced_json_is_accepted(server) -> None:
    server.mode = "fenced"
    assert _orch(server).parse_detailed(TEXT).backend == "llm"


@pytest.mark.parametrize("mode,why", [
    ("malformed", "not valid JSON"), ("prose", "not valid JSON"), ("synonym", "not a canonical predicate"),
    ("negative", "distance_m"), ("nan", "distance_m"), ("string_distance", "distance_m"),
    ("empty_head", "anchor.head"), ("between_one_anchor", "anchor2"), ("bad_frame", "frame"),
    ("no_clauses", "clauses"), ("not_chat", "not an OpenAI chat completion"), ("500", "HTTP 500"),
])
def test_bad_answers_fall_back(server, mode: str, why: str) -> None:
    server.mode = mode
    orch = _orch(server)
    res = orch.parse_detailed(TEXT)
    assert res.backend == "embedded"
    assert res.fallback_reason is not None and why in res.fallback_reason, res.fallback_reason
    assert orch.last_fallback_reason == res.fallback_reason
    c = res.query.clauses[0]
    assert (c.predicate, c.anchor.head, c.distance_m) == ("right_of", "fridge", 2.0)


def test_slow_answer_times_out(server) -> None:
    server.mode = "slow"
    t0 = time.monotonic()
    res = _orch(server, timeout_s=0.3).parse_detailed(TEXT)
    assert time.monotonic() - t0 < 1.2
    assert res.backend == "embedded" and "did not answer within" in (res.fallback_reason or "")


def test_unreachable_endpoint_falls_back() -> None:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    orch = Orchestrator(OrchestratorConfig(backend="llm", llm=LlmConfig(base_url=f"http://127.0.0.1:{port}/v1",
                                                                        model="m", timeout_s=1.0)))
    res = orch.parse_detailed(TEXT)
    assert res.backend == "embedded" and "cannot reach" in (res.fallback_reason or "")


def test_api_key_from_environment(server, monkeypatch) -> None:
    monkeypatch.setenv("MAPG_TEST_LLM_KEY", "sekret")
    assert _orch(server, api_key_env="MAPG_TEST_LLM_KEY").parse_detailed(TEXT).backend == "llm"
    assert server.requests[-1][1]["Authorization"] == "Bearer sekret"
    monkeypatch.delenv("MAPG_TEST_LLM_KEY")
    res = _orch(server, api_key_env="MAPG_TEST_LLM_KEY").parse_detailed(TEXT)
    assert res.backend == "embedded" and "MAPG_TEST_LLM_KEY" in (res.fallback_reason or "")


def test_fallback_still_raises_parse_error(server) -> None:
    server.mode = "500"
    with pytest.raises(ParseError):
        _orch(server).parse("go to its left")


def test_system_prompt_has_schema_and_examples() -> None:
    p = system_prompt()
    assert '"enum"' in p and "right_of" in p and "Command: go two meters to the right of the fridge" in p


def test_config_validation() -> None:
    assert OrchestratorConfig().backend == "embedded"
    with pytest.raises(ValidationError, match="model"):
        OrchestratorConfig(backend="llm")
    with pytest.raises(ValidationError):
        LlmConfig(base_url="ftp://x")
    with pytest.raises(ValidationError):
        LlmConfig(timeout_s=0)
    assert LlmConfig(base_url="http://h:1/v1/").base_url == "http://h:1/v1"
