"""The WordNet cache: same answers as nltk, keyed by the data and code, never stale, atomic."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from mapg_robot.grounding import wordnet
from mapg_robot.grounding import wordnet_cache as wnc

WORDS = ("chair", "chairs", "armchair", "sofa", "couch", "fridge", "refrigerator", "shelves", "bookcase", "tv",
         "television", "closet", "toilet", "stool", "bar stool", "trash can", "bin", "lamp", "floor lamp", "desk",
         "table", "coffee table", "oven", "microwave", "dishwasher", "washing machine", "bed", "nightstand",
         "dresser", "wardrobe", "plant", "bicycle", "mirror", "door", "sink", "bathtub", "counter", "cabinet",
         "cupboard", "seating", "storage", "appliance", "box", "furniture", "glasses", "mice", "feet", "children",
         "knives", "buses", "boxes", "dishes", "women", "ponies", "xyzzy", "", "l shaped sofa", "piano")


# ---------------------------------------------------------------- a tiny WordNet-like reader
class _Syn:
    def __init__(self, name: str, lexname: str, lemmas: list[str], ups: list["_Syn"]) -> None:
        self._n, self._lex, self._lemmas, self._ups = name, lexname, lemmas, ups

    def name(self) -> str:
        return self._n

    def lexname(self) -> str:
        return self._lex

    def lemma_names(self) -> list[str]:
        return self._lemmas

    def hypernyms(self) -> list["_Syn"]:
        return self._ups

    def instance_hypernyms(self) -> list["_Syn"]:
        return []


class _Reader:
    MORPHOLOGICAL_SUBSTITUTIONS = {"n": [("s", ""), ("ies", "y"), ("ves", "f")]}

    def __init__(self, seat_lemma: str = "seat") -> None:
        entity = _Syn("entity.n.01", "noun.Tops", ["entity"], [])
        seat = _Syn(f"{seat_lemma}.n.03", "noun.artifact", [seat_lemma], [entity])
        chair = _Syn("chair.n.01", "noun.artifact", ["chair"], [seat])
        chair_person = _Syn("chair.n.04", "noun.person", ["chair", "chairperson"], [entity])
        shelf = _Syn("shelf.n.01", "noun.artifact", ["shelf"], [entity])
        self._by_offset = {1: entity, 2: seat, 3: chair, 4: chair_person, 5: shelf}
        self._lemma_pos_offset_map = {"entity": {"n": [1]}, seat_lemma: {"n": [2]}, "chair": {"n": [3, 4]},
                                      "chairperson": {"n": [4]}, "shelf": {"n": [5]}}
        self._exception_map = {"n": {"mice": ["mouse"]}}

    def synset_from_pos_and_offset(self, pos: str, off: int) -> _Syn:
        return self._by_offset[off]


@pytest.fixture
def fake_wordnet(tmp_path: Path, monkeypatch: pytest.MonkeyPatch):
    """A WordNet root of four small files, the tiny reader above and an empty cache folder."""
    root = tmp_path / "wn"
    root.mkdir()
    for name in wnc.SOURCE_FILES:
        (root / name).write_text(name)
    calls = []

    def reader(r: str, nouns_only: bool = True) -> _Reader:
        calls.append(r)
        return _Reader()
    monkeypatch.setenv("MAPG_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(wordnet, "find_root", lambda: str(root))
    monkeypatch.setattr(wordnet, "load_reader", reader)
    wordnet.reset()
    yield root, calls
    monkeypatch.undo()
    wordnet.reset()


def test_built_then_read_from_the_cache(fake_wordnet) -> None:
    root, calls = fake_wordnet
    assert wordnet.available() and wordnet.status().cache.startswith("written")
    assert wordnet.noun_senses("chairs") == ("chair.n.01",)  # morphy, then only the thing sense
    assert wordnet.ancestors("chair") == {"chair.n.01": 0, "seat.n.03": 1, "entity.n.01": 2}
    assert wordnet.synset_depth("chair.n.01") == 2 and wordnet.morphy("shelves") == "shelf"
    assert wordnet.lemma_names("chair") == frozenset({"chair"}) and wordnet.morphy("mice") is None
    wordnet.reset()
    assert wordnet.available() and wordnet.status().cache.startswith("read") and len(calls) == 1
    assert wordnet.ancestors("chair")["seat.n.03"] == 1


def test_changed_data_rebuilds_and_never_reads_the_old_cache(fake_wordnet, monkeypatch) -> None:
    root, calls = fake_wordnet
    assert wordnet.ancestors("chair").get("seat.n.03") == 1
    # the WordNet files change (a new package): size and mtime change, the old cache is not used
    monkeypatch.setattr(wordnet, "load_reader", lambda r, nouns_only=True: calls.append(r) or _Reader("throne"))
    (root / "data.noun").write_text("data.noun, a newer release")
    wordnet.reset()
    assert wordnet.ancestors("chair") == {"chair.n.01": 0, "throne.n.03": 1, "entity.n.01": 2}
    assert wordnet.status().cache.startswith("written") and len(calls) == 2
    old = os.stat(root / "noun.exc")
    os.utime(root / "noun.exc", ns=(old.st_atime_ns, old.st_mtime_ns + 10**9))  # same size, newer
    wordnet.reset()
    assert wordnet.available() and wordnet.status().cache.startswith("written") and len(calls) == 3


def test_a_new_code_version_or_a_damaged_file_is_rebuilt(fake_wordnet, monkeypatch) -> None:
    root, calls = fake_wordnet
    assert wordnet.available()
    path = Path(wordnet.status().cache.split()[1])
    path.write_bytes(b"SQLite format 3\x00 but truncated")
    wordnet.reset()
    assert wordnet.available() and "damaged" in wordnet.status().cache and len(calls) == 2
    assert wordnet.noun_senses("chair") == ("chair.n.01",)
    key = wnc.cache_key(root, wordnet.LEXNAMES, wordnet.THING_LEXNAMES)
    monkeypatch.setattr(wnc, "CACHE_VERSION", wnc.CACHE_VERSION + 1)
    assert wnc.cache_key(root, wordnet.LEXNAMES, wordnet.THING_LEXNAMES) != key
    with pytest.raises(wnc.CacheError):  # the file of the old version is refused even under its old name
        wnc.Lexicon.open(path, key)


def test_unwritable_cache_keeps_the_lexicon_in_memory(fake_wordnet, tmp_path, monkeypatch) -> None:
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("a file where the cache folder should be")
    monkeypatch.setenv("MAPG_CACHE_DIR", str(blocker))
    wordnet.reset()
    assert wordnet.available() and wordnet.status().cache.startswith("not written")
    assert wordnet.ancestors("chair").get("seat.n.03") == 1
    assert not list(tmp_path.glob("**/*.tmp"))  # no temporary file left behind


def test_cache_off_builds_in_memory(fake_wordnet, tmp_path) -> None:
    try:
        wordnet.configure(cache=False)
        assert wordnet.available() and wordnet.status().cache == "off"
        assert wordnet.noun_senses("chair") == ("chair.n.01",)
        assert not list(tmp_path.glob("cache/*"))
    finally:
        wordnet.configure(cache=True)


# ---------------------------------------------------------------- the real WordNet
def test_cached_answers_equal_nltk_on_the_system_wordnet() -> None:
    """Every relation, through the cache, equals what nltk's reader says (the pre-cache code)."""
    root = wordnet.find_root()
    if root is None:
        pytest.skip("no WordNet database on this machine (Debian package wordnet-base)")
    wordnet.reset()
    assert wordnet.available()
    wn = wordnet.load_reader(root)

    def senses(w: str, k: int = 4) -> tuple[str, ...]:
        if not w.strip():
            return ()
        syns = wn.synsets(wordnet._key(w), "n")
        return tuple(s.name() for s in syns if s.lexname() in wordnet.THING_LEXNAMES)[:k]

    def ancestors(w: str, steps: int = 4) -> dict[str, int]:
        out: dict[str, int] = {}
        frontier = [wn.synset(n) for n in senses(w)]
        for step in range(steps + 1):
            nxt = []
            for s in frontier:
                if s.name() not in out:
                    out[s.name()] = step
                    nxt.extend(s.hypernyms() + s.instance_hypernyms())
            frontier = nxt
        return out

    for w in WORDS:
        assert wordnet.noun_senses(w) == senses(w), w
        assert wordnet.noun_senses(w, 8) == senses(w, 8), w
        assert wordnet.ancestors(w) == ancestors(w), w
        assert wordnet.ancestors(w, 3) == ancestors(w, 3), w
        want = frozenset(n.lower().replace("_", " ") for s in senses(w)[:1] for n in wn.synset(s).lemma_names())
        assert wordnet.lemma_names(w) == want, w
        base = wn.morphy(wordnet._key(w), "n") if w.strip() else None
        assert wordnet.morphy(w) == (base.replace("_", " ") if base else None), w
        for name in ancestors(w):
            assert wordnet.synset_depth(name) == wn.synset(name).min_depth(), name
