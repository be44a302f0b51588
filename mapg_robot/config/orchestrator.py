"""Orchestrator settings: which backend turns command text into clauses, and the optional LLM endpoint."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator


class LlmConfig(BaseModel):
    """An OpenAI-compatible chat endpoint (POST {base_url}/chat/completions), e.g. a local
    llama.cpp / vLLM / Ollama server or a hosted API. Any failure falls back to the embedded parser."""

    model_config = ConfigDict(extra="forbid")

    base_url: str = Field("http://127.0.0.1:8080/v1", description="Endpoint root; /chat/completions is appended")
    model: str = Field("", description="Model name sent in the request (required for backend: llm)")
    api_key_env: str | None = Field(None, pattern=r"^[A-Za-z_][A-Za-z0-9_]*$",
                                    description="Name of the environment variable holding the API key (sent as "
                                                "'Authorization: Bearer'); null sends no key")
    timeout_s: float = Field(5.0, gt=0, le=300, description="Whole-request deadline (s); slower answers fall back")
    temperature: float = Field(0.0, ge=0, le=2)
    max_tokens: int = Field(1024, ge=64, le=32768)
    max_response_bytes: int = Field(1_000_000, ge=1024, le=64_000_000)

    @field_validator("base_url")
    @classmethod
    def _http(cls, v: str) -> str:
        if not v.startswith(("http://", "https://")):
            raise ValueError("must start with http:// or https://")
        return v.rstrip("/")


class OrchestratorConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    backend: Literal["embedded", "llm"] = Field("embedded", description="embedded: deterministic offline parser; "
                                                "llm: the endpoint below, falling back to embedded on any failure")
    llm: LlmConfig = LlmConfig()

    @model_validator(mode="after")
    def _model_set(self) -> "OrchestratorConfig":
        if self.backend == "llm" and not self.llm.model:
            raise ValueError("llm.model must be set when backend is 'llm'")
        return self
