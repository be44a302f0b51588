"""The console password: a salted scrypt hash in config, never the password itself (pure, hashlib only).

    encoded = hash_password("correct horse")   # 'scrypt$16384$8$1$<salt b64>$<key b64>': console.password_hash
    verify_password("correct horse", encoded)  # True, compared in constant time

`mapg console --hash-password` prints `encoded` to paste into the YAML config. The cost
parameters travel with the hash, so raising them later keeps old hashes valid.
"""

from __future__ import annotations

import base64
import binascii
import hashlib
import hmac
import os

from mapg_robot.errors import MapgError

SCHEME = "scrypt"
N, R, P = 2**14, 8, 1  # 16 MiB and ~50 ms per check on one core: slow for guessing, quick for a login
KEY_BYTES, SALT_BYTES = 32, 16
MIN_PASSWORD_CHARS = 8
_MAX_N, _MAX_R, _MAX_P = 2**20, 32, 16  # bounds on what a config may ask for (memory = 128 * r * N)


def _b64(raw: bytes) -> str:
    return base64.b64encode(raw).decode("ascii")


def _key(password: str, salt: bytes, n: int, r: int, p: int, size: int) -> bytes:
    return hashlib.scrypt(password.encode("utf-8"), salt=salt, n=n, r=r, p=p, dklen=size,
                          maxmem=128 * r * n + 1024 * 1024)


def hash_password(password: str, salt: bytes | None = None, n: int = N, r: int = R, p: int = P) -> str:
    """The encoded salted hash of `password`; MapgError when it is shorter than MIN_PASSWORD_CHARS."""
    if not isinstance(password, str) or len(password) < MIN_PASSWORD_CHARS:
        raise MapgError(f"the console password must have at least {MIN_PASSWORD_CHARS} characters")
    salt = os.urandom(SALT_BYTES) if salt is None else salt
    return f"{SCHEME}${n}${r}${p}${_b64(salt)}${_b64(_key(password, salt, n, r, p, KEY_BYTES))}"


def parse_hash(encoded: str) -> tuple[int, int, int, bytes, bytes]:
    """(n, r, p, salt, key) of an encoded hash; ValueError (one sentence) when it is not one."""
    parts = str(encoded).split("$")
    hint = "make one with `mapg console --hash-password`"
    if len(parts) != 6 or parts[0] != SCHEME:
        raise ValueError(f"not a {SCHEME}$N$r$p$salt$hash password hash; {hint}")
    try:
        n, r, p = (int(v) for v in parts[1:4])
        salt, key = base64.b64decode(parts[4], validate=True), base64.b64decode(parts[5], validate=True)
    except (ValueError, binascii.Error):
        raise ValueError(f"the password hash has a malformed number or base64 field; {hint}") from None
    if not (2 <= n <= _MAX_N and n & (n - 1) == 0 and 1 <= r <= _MAX_R and 1 <= p <= _MAX_P):
        raise ValueError(f"the password hash asks for scrypt N={n}, r={r}, p={p}: N must be a power of two "
                         f"up to {_MAX_N}, r at most {_MAX_R}, p at most {_MAX_P}")
    if len(salt) < 8 or len(key) < 16:
        raise ValueError(f"the password hash has a salt or key too short to be one of ours; {hint}")
    return n, r, p, salt, key


def verify_password(password: str, encoded: str) -> bool:
    """True when `password` hashes to `encoded` (constant-time compare); a malformed hash is False."""
    try:
        n, r, p, salt, key = parse_hash(encoded)
    except ValueError:
        return False
    if not isinstance(password, str) or len(password) > 1024:
        return False
    return hmac.compare_digest(_key(password, salt, n, r, p, len(key)), key)
