"""The WordNet relations the Grounding Agent uses, in a versioned on-disk cache (SQLite).

nltk's reader needs 1-2 s of CPU to load the noun database in every process. The Grounding
Agent asks WordNet only five things of nouns (`wordnet.py`): the "thing" senses of a word
(after nltk's morphy), their lemma names, hypernym steps, synset depths and morphy's base form.
`build(reader, path)` extracts exactly those relations once (every noun lemma with its thing
synsets, every thing synset and every synset above one, morphy's exception list and suffix
rules) into an SQLite file; `Lexicon` answers them with nltk's own rules in nltk's order, so
cold and warm processes give the same answers, and opening it costs milliseconds (rows are
read as words are asked for). The file lives under `cache_dir()` (MAPG_CACHE_DIR, else
$XDG_CACHE_HOME/mapg-robot, else ~/.cache/mapg-robot), named by a key over CACHE_VERSION, the
thing lexicographer files and the size + mtime of every WordNet file read, which its `meta`
table repeats. It is written atomically (a temporary file, then a rename) and rebuilt whenever
the key, the version or the file does not check out, so a stale or damaged cache is never used.
"""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import tempfile
import threading
from collections.abc import Iterable
from functools import lru_cache
from pathlib import Path
from typing import Any

#: Bump when what the cache holds, or how it is read, changes.
CACHE_VERSION = 1
SCHEMA = "mapg-wordnet-cache"
#: The files of a WordNet root whose content the cached relations come from.
SOURCE_FILES = ("index.noun", "data.noun", "noun.exc", "lexnames")


class CacheError(ValueError):
    """A cache file that cannot be used (absent, damaged, for other data or another version)."""


def cache_dir() -> Path:
    env = os.environ.get("MAPG_CACHE_DIR")
    if env:
        return Path(env)
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg) if xdg else Path.home() / ".cache") / "mapg-robot"


def cache_key(root: str | Path, lexnames_fallback: Path, thing_lexnames: Iterable[str]) -> str:
    """Hex key over the cache version, the thing lexnames and size + mtime of each source file
    (the shipped `lexnames` when the root has none)."""
    h = hashlib.sha256(f"{SCHEMA}-v{CACHE_VERSION}|{','.join(sorted(thing_lexnames))}".encode())
    for name in SOURCE_FILES:
        p = Path(root) / name
        if name == "lexnames" and not p.is_file():
            p = lexnames_fallback
        st = p.stat()
        h.update(f"|{name}:{p.resolve()}:{st.st_size}:{st.st_mtime_ns}".encode())
    return h.hexdigest()[:24]


def cache_path(key: str, directory: Path | None = None) -> Path:
    return (directory or cache_dir()) / f"wordnet-nouns-{key}.sqlite"


class Lexicon:
    """Read-only queries on a cache database (thread-safe; answers are memoised per process)."""

    def __init__(self, conn: sqlite3.Connection) -> None:
        self._conn, self._lock = conn, threading.Lock()
        subs = self._meta().get("substitutions")
        self.substitutions: list[tuple[str, str]] = [tuple(x) for x in json.loads(subs or "[]")]
        self._row = lru_cache(maxsize=65536)(self._row_uncached)

    @classmethod
    def open(cls, path: Path, key: str) -> "Lexicon":
        """The cache at `path` if it is for `key` and this code version; CacheError otherwise."""
        if not path.is_file():
            raise CacheError(f"no cache at {path}")
        try:
            conn = sqlite3.connect(f"file:{path}?mode=ro", uri=True, check_same_thread=False)
            lex = cls(conn)
            meta = lex._meta()
        except sqlite3.Error as e:
            raise CacheError(f"the cache {path} is damaged ({e})") from None
        want = {"schema": SCHEMA, "version": str(CACHE_VERSION), "key": key, "complete": "1"}
        if any(meta.get(k) != v for k, v in want.items()):
            conn.close()
            raise CacheError(f"the cache {path} is for another WordNet database or code version")
        return lex

    def _meta(self) -> dict[str, str]:
        with self._lock:
            return dict(self._conn.execute("SELECT k, v FROM meta").fetchall())

    def _row_uncached(self, table: str, name: str) -> tuple | None:
        cols = {"lemma": "senses", "exc": "bases", "synset": "lemmas, hypernyms, depth"}[table]
        with self._lock:
            return self._conn.execute(f"SELECT {cols} FROM {table} WHERE name = ?", (name,)).fetchone()

    def _morphy_forms(self, form: str) -> list[str]:
        """nltk's WordNetCorpusReader._morphy for nouns."""
        exc = self._row("exc", form)
        if exc is not None:
            forms = exc[0].split()
        else:
            forms = [form[: -len(old)] + new for old, new in self.substitutions if form.endswith(old)]
        out: list[str] = []
        for f in [form, *forms]:
            if f not in out and self._row("lemma", f) is not None:
                out.append(f)
        return out

    def morphy(self, key: str) -> str | None:
        forms = self._morphy_forms(key)
        return forms[0] if forms else None

    def thing_senses(self, key: str) -> list[str]:
        """Thing synsets of nltk's synsets(key, 'n'), in its order (morphy forms, then offsets)."""
        return [s for form in self._morphy_forms(key.lower()) for s in self._row("lemma", form)[0].split()]

    def _synset(self, name: str) -> tuple:
        row = self._row("synset", name)
        if row is None:
            raise KeyError(name)
        return row

    def lemma_names(self, synset: str) -> list[str]:
        return [x for x in self._synset(synset)[0].split("|") if x]

    def hypernyms(self, synset: str) -> list[str]:
        return self._synset(synset)[1].split()

    def depth(self, synset: str) -> int:
        return int(self._synset(synset)[2])

    def has_synset(self, synset: str) -> bool:
        return self._row("synset", synset) is not None


def _extract(reader: Any, thing_lexnames: Iterable[str]) -> tuple[dict, dict, dict, list]:
    """(lemma -> thing synset names, synset -> (lemmas, hypernyms, depth), exceptions, substitutions)."""
    from nltk.corpus.reader.wordnet import NOUN

    things = frozenset(thing_lexnames)
    senses: dict[str, list[str]] = {}
    kept: dict[str, Any] = {}
    for lemma, by_pos in reader._lemma_pos_offset_map.items():  # noqa: SLF001 - the raw noun index
        offsets = by_pos.get(NOUN)
        if offsets is None:
            continue
        names = []
        for off in offsets:
            s = reader.synset_from_pos_and_offset(NOUN, off)
            if s.lexname() in things:
                names.append(s.name())
                kept[s.name()] = s
        senses[lemma] = names
    depth: dict[str, int] = {}

    def min_depth(s: Any) -> int:  # nltk's Synset.min_depth, memoised
        n = s.name()
        if n not in depth:
            ups = s.hypernyms() + s.instance_hypernyms()
            depth[n] = 1 + min(min_depth(h) for h in ups) if ups else 0
        return depth[n]

    synsets: dict[str, tuple[str, str, int]] = {}
    todo = list(kept.values())
    while todo:
        s = todo.pop()
        if s.name() in synsets:
            continue
        ups = s.hypernyms() + s.instance_hypernyms()
        lemmas = "|".join(n.lower().replace("_", " ") for n in s.lemma_names()) if s.name() in kept else ""
        synsets[s.name()] = (lemmas, " ".join(h.name() for h in ups), min_depth(s))
        todo.extend(ups)
    exc = {k: " ".join(v) for k, v in reader._exception_map[NOUN].items()}  # noqa: SLF001
    subs = [list(x) for x in reader.MORPHOLOGICAL_SUBSTITUTIONS[NOUN]]
    return senses, synsets, exc, subs


def build(reader: Any, thing_lexnames: Iterable[str], path: Path | None, key: str) -> Lexicon:
    """Extract the relations from an nltk WordNetCorpusReader into the cache file `path`, written
    atomically (OSError when it cannot be), or into memory (path None); the opened Lexicon."""
    senses, synsets, exc, subs = _extract(reader, thing_lexnames)
    tmp = None
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
        os.close(fd)
    try:
        conn = sqlite3.connect(tmp or ":memory:", check_same_thread=False)
        with conn:
            conn.executescript("CREATE TABLE meta (k TEXT PRIMARY KEY, v TEXT);"
                               "CREATE TABLE lemma (name TEXT PRIMARY KEY, senses TEXT) WITHOUT ROWID;"
                               "CREATE TABLE exc (name TEXT PRIMARY KEY, bases TEXT) WITHOUT ROWID;"
                               "CREATE TABLE synset (name TEXT PRIMARY KEY, lemmas TEXT, hypernyms TEXT,"
                               " depth INTEGER) WITHOUT ROWID;")
            conn.executemany("INSERT INTO lemma VALUES (?, ?)", ((k, " ".join(v)) for k, v in senses.items()))
            conn.executemany("INSERT INTO exc VALUES (?, ?)", exc.items())
            conn.executemany("INSERT INTO synset VALUES (?, ?, ?, ?)", ((k, *v) for k, v in synsets.items()))
            conn.executemany("INSERT INTO meta VALUES (?, ?)", [
                ("schema", SCHEMA), ("version", str(CACHE_VERSION)), ("key", key),
                ("substitutions", json.dumps(subs)), ("complete", "1")])
        if tmp is None:
            return Lexicon(conn)
        conn.close()
        os.chmod(tmp, 0o644)  # mkstemp makes it private; the cache holds public data
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise
    return Lexicon.open(path, key)
