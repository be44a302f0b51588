"""Words a speech recogniser put for an object's name, a token pre-pass (issue 12, speech transcripts): in text
as a recogniser writes it (lower case, no punctuation), a real word that names no thing, in the place of a noun
phrase's head, one slip from exactly one noun of the word lists or the grounding's labels, with the same first
letter ("wait near the lamb in the corner" -> lamp), or a modifier that makes a compound of the head ("the dying
table" -> dining table, "the white bored" -> whiteboard). "Names no thing": no noun sense in WordNet, or an animal
first and no artifact -- a leak, a fire, a pile or a stain are things one is sent to or kept from and are never
changed, nor are words of the lists themselves or typed text with capitals or commas. Two words heard for one
spatial word are joined ("a bout a metre" -> about, "to words the window" -> towards)."""

from __future__ import annotations

from functools import lru_cache

from mapg_robot.grounding.orchestrator import lexicon as lx

_PUNCT = {",", ";", ":", ".", "!", "?"}
_AFTER_HEAD = {"and", "please", "so", "but", "because", "then", "now", "there", "again", "for", "while"}
_ANIMAL, _ARTIFACT = 5, 6


def _distance(a: str, b: str, cap: int) -> int:
    """Levenshtein distance, or cap + 1 once it exceeds cap."""
    if abs(len(a) - len(b)) > cap:
        return cap + 1
    row = list(range(len(b) + 1))
    for i, ca in enumerate(a, 1):
        prev, row[0] = row[0], i
        best = row[0]
        for j, cb in enumerate(b, 1):
            prev, row[j] = row[j], min(row[j] + 1, row[j - 1] + 1, prev + (ca != cb))
            best = min(best, row[j])
        if best > cap:
            return cap + 1
    return row[-1]


@lru_cache(maxsize=4096)
def _no_kind(w: str) -> bool:
    """A modifier that says no kind of thing ("dying"): no word-list noun, no artifact among its senses."""
    from mapg_robot.grounding.orchestrator.wn_nouns import _lexfiles

    try:
        return len(w) >= 4 and w.isalpha() and w not in lx.NOUNS and w not in lx.ATTRIBUTES and \
            _ARTIFACT not in _lexfiles(w)
    except (OSError, ValueError, IndexError):
        return False


@lru_cache(maxsize=4096)
def _no_thing(w: str) -> bool:
    """A word that is neither a word-list noun nor a WordNet artifact or person ("lamb", "planet", "bored")."""
    from mapg_robot.grounding.orchestrator.normalize import closed_words
    from mapg_robot.grounding.orchestrator.wn_nouns import _lexfiles

    if len(w) < 4 or not w.isalpha() or w in lx.NOUNS or w in closed_words() or w in lx.ATTRIBUTES or \
            w in lx.UNITS or w in lx.NUMBER_WORDS or w in lx.PRED_PHRASES_WORDS or lx.GERUNDS.get(w, w) in lx.NAV_VERBS:
        return False
    try:
        files = _lexfiles(w)
    except (OSError, ValueError, IndexError):
        return False
    return not files or files[0] == _ANIMAL and _ARTIFACT not in files


@lru_cache(maxsize=1)
def _names() -> frozenset[str]:
    """The word lists' nouns and the grounding's labels (its compounds: "dining table", "filing cabinet")."""
    from mapg_robot.grounding.orchestrator.wn_nouns import _label_words

    return frozenset(lx.NOUNS | {w for w in _label_words() if w.replace(" ", "").isalpha()})


@lru_cache(maxsize=4096)
def _nearest(said: str, cap: int) -> str | None:
    """The one noun (spaces ignored) within cap slips of `said`, None when none or several; of equals, the one as
    long as what was said (a recogniser swaps a sound more often than it drops one: "lamb" -> lamp, not lab)."""
    best, found = cap + 1, []
    for n in _names():                      # (same first sound: "lamb" / "lamp", "bored" / "board")
        if n[0] != said[0] or abs(len(n) - len(said)) > cap + 1:
            continue
        d = _distance(said, n.replace(" ", ""), best)
        if d < best:
            best, found = d, [n]
        elif d == best:
            found.append(n)
    if len(found) > 1:
        found = [n for n in found if len(n.replace(" ", "")) == len(said)]
    return found[0] if best <= cap and len(found) == 1 else None


def _head_at(toks: list[str], k: int) -> bool:
    nxt = toks[k + 1] if k + 1 < len(toks) else None
    return nxt is None or nxt in _PUNCT or nxt in _AFTER_HEAD or nxt in lx.PRED_PHRASES_WORDS


def transcript(text: str) -> bool:
    """Text as a recogniser writes it: no capital letter and no punctuation but a final full stop."""
    body = text.strip().rstrip(".")
    return bool(body) and body == body.lower() and not any(c in body for c in ",;:!?.\u2014")


_SPATIAL = {"about", "around", "towards", "toward", "behind", "beside", "between", "beyond", "across", "inside",
            "outside", "below", "above", "beneath", "underneath", "along", "against"}
_BEFORE_NP = {"the", "a", "an", "my", "your", "our", "this", "that", "half"}


def _split_words(toks: list[str]) -> list[str]:
    """ "go a bout a meter from", "move to words the window": two words heard for one spatial word (joined, one
    slip at most, before a noun phrase or a number)."""
    out: list[str] = []
    k = 0
    while k < len(toks):
        nxt = toks[k + 2] if k + 2 < len(toks) else None
        if k + 1 < len(toks) and (nxt in _BEFORE_NP or nxt is not None and (nxt.isdigit() or nxt in lx.NUMBER_WORDS)):
            joined = toks[k] + toks[k + 1]
            word = next((w for w in _SPATIAL if w[0] == joined[0] and _distance(joined, w, 1) <= 1), None)
            if word is not None and joined not in lx.NOUNS:
                out.append(word)
                k += 2
                continue
        out.append(toks[k])
        k += 1
    return out


def misheard(toks: list[str], text: str = "") -> list[str]:
    if not transcript(text):
        return toks
    out = _split_words(toks)
    for k in range(1, len(out)):
        w, prev = out[k], out[k - 1]
        if not _head_at(out, k):
            continue
        if _no_thing(w) and (prev in lx.DETERMINERS or prev in lx.ATTRIBUTES):
            pair = _nearest(prev + w, 2) if len(prev + w) >= 8 and prev in lx.ATTRIBUTES else None
            fix = pair if pair is not None and pair.replace(" ", "").startswith(prev) else _nearest(w, 1)
            if fix is not None and (fix != pair or pair is None):
                out[k] = fix                        # "the lamb" -> the lamp
            elif fix is not None:
                out[k - 1:k + 1] = [fix, ""]        # "the white bored" -> the whiteboard
        elif w in lx.NOUNS and k >= 2 and out[k - 2] in lx.DETERMINERS and _no_kind(prev) and \
                f"{prev} {w}" not in _names():
            fix = _nearest(prev + w, 2)
            if fix is not None and fix.endswith(" " + w):
                out[k - 1] = fix[:-len(w) - 1]     # "the dying table" -> the dining table
    return [w for w in out if w]
