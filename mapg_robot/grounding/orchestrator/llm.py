"""Optional LLM backend: an OpenAI-compatible chat endpoint asked for clause JSON.

The request is a plain HTTP POST {base_url}/chat/completions (standard library only) with the
schema and few-shot examples in the system prompt and `response_format: json_object`. The
answer is validated strictly (schema.py); anything else — timeout, HTTP error, bad JSON, a
non-canonical predicate — raises LlmError, and the Orchestrator falls back to the embedded parser.
"""

from __future__ import annotations

import http.client
import json
import os
import socket
import time
import urllib.error
import urllib.request
from functools import lru_cache
from typing import Any

from mapg_robot.config.orchestrator import LlmConfig
from mapg_robot.grounding.clauses import PREDICATES, ParsedQuery
from mapg_robot.grounding.orchestrator.schema import CLAUSE_SCHEMA, SchemaError, validate_query

FEW_SHOT = ("go two meters to the right of the fridge", "where is 1 m to the right of the trash can close to the bicycle?",
            "place the cup near the sink and to the left of the microwave", "between the bathtub and the toilet",
            "what object is approximately 2 meters in front of the bed?", "take me 3 feet to the sofa's left",
            "2 m from the tv towards the kitchen")


class LlmError(Exception):
    """Why the LLM backend produced no clauses (one sentence)."""


@lru_cache(maxsize=1)
def system_prompt() -> str:
    """Instructions + schema + examples (the examples are the embedded parser's own output)."""
    from mapg_robot.grounding.orchestrator.parser import parse_outcome

    shots = "\n".join(f"Command: {s}\nJSON: {json.dumps(parse_outcome(s).query.to_json())}" for s in FEW_SHOT)
    return (
        "You turn a robot navigation command or question into Spatial Description Clauses. Answer with ONE JSON "
        "object and nothing else, matching this JSON schema:\n" + json.dumps(CLAUSE_SCHEMA) + "\n"
        f"Rules: predicate is one of {', '.join(PREDICATES)} (synonyms: next to/beside/by -> near, on top of -> on, "
        "under/beneath -> below, over -> above, 'N m from X' -> at_distance, 'go to X' -> near, a room -> in). "
        "anchor.head is the head noun, singular, lower case, compounds kept ('trash can'); attributes are colours, "
        "sizes, materials, shapes ('l shaped', '2 seater'); relations are nested modifiers of the anchor ('the chair "
        "next to the door'). 'between A and B' is one clause with anchor2 = B; towards/away_from put the origin in "
        "anchor and the target in anchor2. distance_m is in metres (1 ft = 0.3048 m, 1 in = 0.0254 m) or null; "
        "hedged is true for 'about', 'roughly', 'a couple of'. frame: 'intrinsic' for 'its left', \"the sofa's left\"; "
        "'relative' for 'from my view', 'as I see it'; 'absolute' for north/south/east/west; else 'auto'. type: "
        "object_to_object for 'which/what object is ...', else object_to_world. The robot itself is head 'viewer'.\n"
        + shots)


def _read(resp: Any, deadline: float, limit: int) -> bytes:
    chunks, total = [], 0
    while True:
        if time.monotonic() > deadline:
            raise LlmError("the LLM endpoint did not answer within the timeout")
        b = resp.read(65536)
        if not b:
            return b"".join(chunks)
        total += len(b)
        if total > limit:
            raise LlmError(f"the LLM answer is larger than {limit} bytes")
        chunks.append(b)


def _content(raw: bytes) -> str:
    try:
        doc = json.loads(raw)
        content = doc["choices"][0]["message"]["content"]
    except (ValueError, KeyError, IndexError, TypeError):
        raise LlmError("the LLM endpoint's answer is not an OpenAI chat completion") from None
    if not isinstance(content, str):
        raise LlmError("the LLM answer has no text content")
    s = content.strip()
    if s.startswith("```"):                     # tolerate a fenced block around the JSON
        s = s.strip("`").removeprefix("json").strip()
    return s


def llm_parse(text: str, cfg: LlmConfig) -> ParsedQuery:
    """Clauses from the endpoint, validated; raises LlmError on any failure."""
    body = {"model": cfg.model, "temperature": cfg.temperature, "max_tokens": cfg.max_tokens,
            "response_format": {"type": "json_object"},
            "messages": [{"role": "system", "content": system_prompt()}, {"role": "user", "content": text}]}
    headers = {"Content-Type": "application/json", "Accept": "application/json"}
    if cfg.api_key_env:
        key = os.environ.get(cfg.api_key_env)
        if not key:
            raise LlmError(f"the API key variable {cfg.api_key_env} is not set")
        headers["Authorization"] = f"Bearer {key}"
    url = f"{cfg.base_url}/chat/completions"
    req = urllib.request.Request(url, data=json.dumps(body).encode(), headers=headers, method="POST")
    deadline = time.monotonic() + cfg.timeout_s
    try:
        with urllib.request.urlopen(req, timeout=cfg.timeout_s) as resp:  # noqa: S310 (http(s) enforced by config)
            raw = _read(resp, deadline, cfg.max_response_bytes)
    except urllib.error.HTTPError as exc:
        raise LlmError(f"the LLM endpoint answered HTTP {exc.code}") from None
    except urllib.error.URLError as exc:
        if isinstance(exc.reason, (socket.timeout, TimeoutError)):
            raise LlmError(f"the LLM endpoint did not answer within {cfg.timeout_s:g} s") from None
        raise LlmError(f"cannot reach the LLM endpoint {url}: {exc.reason}") from None
    except (socket.timeout, TimeoutError):
        raise LlmError(f"the LLM endpoint did not answer within {cfg.timeout_s:g} s") from None
    except (OSError, http.client.HTTPException, ValueError) as exc:
        raise LlmError(f"the LLM request failed: {exc.__class__.__name__}: {exc}") from None
    content = _content(raw)
    try:
        doc = json.loads(content)
    except ValueError:
        raise LlmError("the LLM answer is not valid JSON") from None
    try:
        return validate_query(doc, text.strip())
    except SchemaError as exc:
        raise LlmError(f"the LLM answer does not match the clause schema: {exc}") from None
