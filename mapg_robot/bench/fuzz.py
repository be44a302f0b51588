"""Bad input, generated (issue 16 targets): commands, damaged logs, bad configs, odd CLI arguments.

Each generator is seeded; each runner feeds its cases to the real entry point and sorts the
outcomes into what is allowed (ok, refused in one sentence, salvaged) and what is a bug:
`crash` (any other exception, a traceback, exit 3), `wrong` (an exit-0 answer with a sign
flipped or a distance clipped). The odd-argument runs of every `mapg` command live with the CLI
(`mapg_robot/cli/fuzz_cli.py`). `tests/test_fuzz.py` runs a sample in `make test`; `mapg bench
fuzz` the full counts (1,000 / 100 / 100 / every command).
"""

from __future__ import annotations

import random
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

BASE_COMMANDS = [
    "go 2 m to the right of the fridge", "go to the bed", "go 1 meter in front of the sofa",
    "park between the sofa and the tv", "where is the lamp?", "go near the kitchen table",
    "go 150 centimeters to the left of the bed", "I'd like you 1 m behind the armchair",
]
NUMBERS = ["-3 m", "− 2 m", "minus two meters", "negative 1 m", "1/0 m", "0/0 meters", "3+4 m", "1e999 m",
           "nan m", "inf meters", "9" * 400 + " m", "ten thousand metres", "5000 m", "0.0000001 mm",
           "1" * 30 + " cm", "two hundred thousand feet", "1,000,000 m", "-0 m", "1e-400 m", "0x10 m"]
JUNK = ["[bold]", "[/x]", ":smile:", "\x00", "\x1b[31m", "\u202e", "😀" * 5, "'; DROP TABLE --", "$(reboot)",
        "\\", "%s%n", "{}", "\ufeff", "ﬁ", "𝟚 m", "２ m", "\t\n\r", "", " " * 50, "?" * 30, "the " * 60]


@dataclass
class Outcome:
    counts: Counter = field(default_factory=Counter)
    bugs: list[str] = field(default_factory=list)  # the inputs classed crash / wrong, with why

    def add(self, kind: str, what: str = "") -> None:
        self.counts[kind] += 1
        if kind in ("crash", "wrong") and len(self.bugs) < 20:
            self.bugs.append(what[:300])

    @property
    def total(self) -> int:
        return sum(self.counts.values())


def bad_commands(n: int, seed: int = 0) -> list[str]:
    rng = random.Random(seed)
    out = []
    for _ in range(n):
        base = rng.choice(BASE_COMMANDS)
        r = rng.random()
        if r < 0.45:
            out.append(re.sub(r"\d+(?:\.\d+)?\s*(?:m|meters?|centimeters|cm)\b", rng.choice(NUMBERS), base, count=1)
                       if re.search(r"\d", base) else f"go {rng.choice(NUMBERS)} left of the bed")
        elif r < 0.8:
            words = base.split()
            words.insert(rng.randrange(len(words) + 1), rng.choice(JUNK))
            out.append(" ".join(words))
        elif r < 0.9:
            out.append((base + " ") * rng.randint(20, 200))
        else:
            out.append("".join(chr(rng.randint(1, 0x2FFF)) for _ in range(rng.randint(1, 80))))
    return out


def _wrong_number(text: str, distances: list[float]) -> str | None:
    """Why an exit-0 parse is wrong: a negative number read as positive, or a huge one clipped."""
    low = text.lower()
    if re.search(r"(?<![\w.\d])[-−]\s*\d|\b(?:minus|negative)\b", low) and distances:
        return f"a negative distance was read as {distances}"
    big = [float(m) for m in re.findall(r"\d+(?:\.\d+)?", low.replace(",", "")) if len(m) < 300]
    if any(b > 1000 for b in big) and distances and max(distances) <= 1000 and not re.search(r"cm|mm|centi|milli", low):
        return f"a distance over 1000 was read as {distances}"
    return None


def run_commands(texts: list[str]) -> Outcome:
    from mapg_robot.grounding.orchestrator import Orchestrator, ParseError

    orch, out = Orchestrator(), Outcome()
    for text in texts:
        try:
            q = orch.parse(text)
        except ParseError as exc:
            msg = str(exc)
            out.add("refused" if msg and "\n" not in msg and len(msg) < 600 else "crash", f"{text!r}: {msg!r}")
            continue
        except Exception as exc:  # noqa: BLE001 - a bug, counted
            out.add("crash", f"{text!r}: {exc.__class__.__name__}: {exc}")
            continue
        why = _wrong_number(text, [c.distance_m for c in q.clauses if c.distance_m is not None])
        out.add("wrong" if why else "ok", f"{text!r}: {why}")
    return out


def damage(data: bytes, rng: random.Random) -> bytes:
    """One random kind of damage: truncation, a zeroed or random span, flipped bytes, a broken tail."""
    b = bytearray(data)
    kind = rng.choice(("truncate", "zeros", "random", "flips", "tail", "head"))
    n = len(b)
    if kind == "truncate":
        return bytes(b[:rng.randint(9, n - 1)])
    if kind == "tail":
        k = rng.randint(1, min(400, n - 9))
        b[n - k:] = bytes(rng.randrange(256) for _ in range(k))
    elif kind == "head":  # the first chunk (the channels)
        start = rng.randint(8, min(200, n - 2))
        b[start:start + 60] = b"\xff" * len(b[start:start + 60])
    else:
        start = rng.randint(8, n - 2)
        length = rng.randint(1, min(4000, n - start))
        if kind == "zeros":
            b[start:start + length] = bytes(length)
        elif kind == "random":
            b[start:start + length] = bytes(rng.randrange(256) for _ in range(length))
        else:
            for _ in range(rng.randint(1, 20)):
                i = rng.randrange(8, n)
                b[i] ^= 1 << rng.randrange(8)
    return bytes(b)


def run_logs(source: Path, n: int, workdir: Path, seed: int = 0) -> Outcome:
    from mapg_robot.errors import MapgError, TruncatedLogError
    from mapg_robot.logio.reader import read_messages

    rng, out, data = random.Random(seed), Outcome(), Path(source).read_bytes()
    workdir.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        p = workdir / f"damaged_{i}.mcap"
        p.write_bytes(damage(data, rng))
        try:
            for _ in read_messages(p):
                pass
            out.add("ok")
        except TruncatedLogError:
            out.add("salvaged")
        except MapgError as exc:
            out.add("refused" if "\n" not in str(exc) else "crash", f"{p.name}: {exc}")
        except Exception as exc:  # noqa: BLE001 - a bug, counted
            out.add("crash", f"{p.name}: {exc.__class__.__name__}: {exc}")
        p.unlink()
    return out


BAD_VALUES = [".inf", "-.inf", ".nan", "true", "false", "1.0e300", "-1", "0", "'abc'", "[]", "{}", "[1, 2]",
              "null", "'/bad topic'", "99999999999999999999", "'tcp/::::'", "!!binary AAAA", "&a [*a]"]


def bad_configs(n: int, seed: int = 0) -> list[str]:
    """YAML texts: one default setting replaced by a bad value, or a broken document."""
    import yaml

    from mapg_robot.config.app import AppConfig

    rng = random.Random(seed)
    tree = AppConfig().model_dump(mode="json")
    leaves: list[list[str]] = []

    def walk(node, path):
        if isinstance(node, dict):
            for k, v in node.items():
                walk(v, path + [k])
        else:
            leaves.append(path)

    walk(tree, [])
    out = []
    for _ in range(n):
        r = rng.random()
        if r < 0.8:
            path = rng.choice(leaves)
            text = "".join(f"{'  ' * i}{k}:\n" for i, k in enumerate(path[:-1]))
            out.append(text + f"{'  ' * (len(path) - 1)}{path[-1]}: {rng.choice(BAD_VALUES)}\n")
        elif r < 0.9:
            out.append(yaml.safe_dump({rng.choice(list(tree)): rng.choice([1, "x", [1], None])}) + "bus:\n  a: 1\n  a: 2\n")
        else:
            out.append(rng.choice(["a: " + "[" * 3000 + "]" * 3000, "robot: [", "\x00\x01", ": :", "- - -", "{" * 50]))
    return out


def run_configs(texts: list[str], workdir: Path) -> Outcome:
    from mapg_robot.config.app import load_config
    from mapg_robot.errors import ConfigError

    out = Outcome()
    workdir.mkdir(parents=True, exist_ok=True)
    p = workdir / "fuzz.yaml"
    for text in texts:
        p.write_text(text, encoding="utf-8")
        try:
            load_config(p, environ={})
            out.add("ok")
        except ConfigError as exc:
            out.add("refused" if "\n" not in str(exc) else "crash", f"{text[:80]!r}: {exc}")
        except Exception as exc:  # noqa: BLE001 - a bug, counted
            out.add("crash", f"{text[:80]!r}: {exc.__class__.__name__}: {exc}")
    return out
