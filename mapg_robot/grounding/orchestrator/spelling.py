"""Typos in nouns the lexicon does not know: an unknown word one edit from a WordNet noun ("hspital" ->
"hospital", "tble" -> "table", "coference" -> "conference", "lifegard" -> "lifeguard").

Only words that are not English (`normalize._is_english`) are looked at, so a real word is never
"corrected" (a typo that makes another real word, "widow" for "window", is left as said). The candidates
are the noun lemmas of Debian's WordNet (`/usr/share/wordnet/index.noun`) one optimal-string-alignment
edit away, generated from the word (no index to build). They are ranked by the kind of slip (two
letters swapped or one left out, the usual typing slips, before a letter changed or one added); then in
the parser's own noun lexicon first; same first letter; then how often WordNet's tagged corpus saw the
noun (`cntlist.rev`). A tie at the top leaves the word as it was.
"""

from __future__ import annotations

from functools import lru_cache

from mapg_robot.grounding.orchestrator import lexicon as lx

WORDNET_DIR = "/usr/share/wordnet"
_LETTERS = "abcdefghijklmnopqrstuvwxyz"
#: English function words WordNet leaves out (it has nouns, verbs, adjectives and adverbs only).
FUNCTION_WORDS = frozenset("""
about above across after against along alongside amid amidst among amongst around as at atop before behind below
beneath beside besides between beyond but by despite down during except for from in inside into like minus near
nearer nearest next of off on onto opposite out outside over past per plus regarding round since than through
throughout till to toward towards under underneath unlike until unto up upon versus via with within without
although and because both either else even how however if lest neither nor once only or otherwise since so than
that then though thus unless when whenever where whereas wherever whether which while whilst who whoever whom
whose why yet
a an another any anybody anyone anything each every everybody everyone everything few many more most much neither
no nobody none noone nothing other others several some somebody someone something such the these this those
all enough half least less little own same
i me my mine myself you your yours yourself yourselves he him his himself she her hers herself it its itself we us
our ours ourselves they them their theirs themselves one ones
am are is was were be been being have has had having do does did doing done will would shall should can could
may might must ought dare need
not nor yes yeah yep nope okay ok hey hi hello please thanks thank cheers sorry pardon oh ah wow alright
there here where everywhere somewhere anywhere nowhere hence thence whence thereby herein
""".split())


@lru_cache(maxsize=1)
def wordnet_heads() -> dict[str, list[str]]:
    """The first word of each entry of WordNet's index.<pos> and <pos>.exc files, by file name (a file that
    is not installed gives none). Read once for all the word lists here and `normalize.english_words`."""
    out: dict[str, list[str]] = {}
    for pos in ("noun", "verb", "adj", "adv"):
        for name in (f"index.{pos}", f"{pos}.exc"):
            try:
                with open(f"{WORDNET_DIR}/{name}", encoding="utf-8", errors="replace") as f:
                    out[name] = [line.partition(" ")[0] for line in f.read().splitlines() if line and line[0] != " "]
            except OSError:
                out[name] = []
    return out


@lru_cache(maxsize=1)
def _noun_words() -> frozenset[str]:
    """Single-word alphabetic noun and adjective lemmas: the words a noun phrase is made of."""
    h = wordnet_heads()
    return frozenset(w for w in h["index.noun"] + h["index.adj"] if len(w) >= 3 and w.isalpha())


@lru_cache(maxsize=1)
def _compounds() -> str:
    """WordNet's compound nouns and adjectives as one "_two_seater_" string, to look a word up in."""
    h = wordnet_heads()
    return "_" + "_".join(w for w in h["index.noun"] + h["index.adj"] if "_" in w or "-" in w).replace("-", "_") + "_"


def in_compound(w: str) -> bool:
    """A word WordNet has inside a compound noun or adjective ("seater" of "two-seater")."""
    return f"_{w}_" in _compounds()


def noun_lemmas() -> frozenset[str]:
    return _noun_words()


@lru_cache(maxsize=1)
def _sense_counts() -> dict[str, dict[str, int]]:
    """Tagged-corpus counts of each lemma by part of speech ("1" noun, "2" verb), summed over its senses
    (WordNet's cntlist.rev)."""
    out: dict[str, dict[str, int]] = {"1": {}, "2": {}}
    try:
        with open(f"{WORDNET_DIR}/cntlist.rev", encoding="utf-8", errors="replace") as f:
            for line in f:
                key, _, rest = line.partition(" ")
                lemma, _, sense = key.partition("%")
                pos = out.get(sense[:1])
                if pos is not None and sense[1:2] == ":" and lemma.isalpha():
                    pos[lemma] = pos.get(lemma, 0) + int(rest.split()[-1])
    except (OSError, ValueError, IndexError):
        pass
    return out


def noun_counts() -> dict[str, int]:
    return _sense_counts()["1"]


def third_person_verb(w: str) -> bool:
    """ "boils", "arrives", "finishes": the -s form of a word WordNet's tagged corpus saw mostly as a verb
    (at least five times, more than as a noun), so not "lamps" or "lights"."""
    if len(w) < 4 or not w.endswith("s") or w.endswith("ss"):
        return False
    return any(stem and base_verb(stem) for stem in (w[:-1], w[:-2] if w.endswith("es") else None))


def base_verb(w: str) -> bool:
    """ "go", "arrive", "need": a word WordNet's tagged corpus saw mostly as a verb (at least five times, more
    than as a noun), so not "lamp" or "door"."""
    verbs, nouns = _sense_counts()["2"], _sense_counts()["1"]
    return len(w) > 1 and verbs.get(w, 0) >= 5 and verbs.get(w, 0) > nouns.get(w, 0)


def _edits(w: str) -> dict[str, int]:
    """Words one edit from w -> the slip's rank (0: two neighbours swapped or a letter left out of the
    intended word, 1: a letter changed or one too many)."""
    out: dict[str, int] = {}
    splits = [(w[:i], w[i:]) for i in range(len(w) + 1)]
    for a, b in splits:
        for c in _LETTERS:
            out.setdefault(a + c + b, 0)                      # the writer left c out
    for a, b in splits:
        if len(b) > 1:
            out[a + b[1] + b[0] + b[2:]] = 0                  # two neighbours swapped
    for a, b in splits:
        if b:
            out.setdefault(a + b[1:], 1)                      # one letter too many
            for c in _LETTERS:
                if c != b[0]:
                    out.setdefault(a + c + b[1:], 1)          # one letter changed
    out.pop(w, None)
    return out


def correct_unknown_noun(w: str) -> str | None:
    """The noun an unknown word of four letters or more is a typo of, or None when there is none or no
    single best one. The caller has checked that w is not an English word."""
    got = noun_typo(w)
    return got[0] if got else None


def noun_typo(w: str) -> tuple[str, int] | None:
    """`correct_unknown_noun` with the rank of the slip (see `_edits`); a plural is corrected as its
    singular ("nurrses" -> "nurses")."""
    got = _noun_typo(w)
    if got is None and len(w) > 5 and w.endswith("s") and not w.endswith("ss"):
        sing = _noun_typo(w[:-1])
        return None if sing is None else (sing[0] + "s", sing[1])
    return got


def _noun_typo(w: str) -> tuple[str, int] | None:
    if len(w) < 4 or not w.isalpha() or w in FUNCTION_WORDS:
        return None
    lemmas, known = noun_lemmas(), lx.NOUNS
    cands = [(c, slip) for c, slip in _edits(w).items()
             if c in known or c in lemmas or c.endswith("ing") and verb_form(c)]       # "revolving door"
    if len(w) == 4:                                           # short words: only a left-out letter or a swap
        cands = [(c, slip) for c, slip in cands if slip == 0]
    if cands and in_compound(w):                             # a word after all, inside a compound
        return None
    words = {c for c, _ in cands}
    cands = [(c, slip) for c, slip in cands if not (c.endswith("s") and c[:-1] in words)]   # one noun, not two
    if not cands:
        return None
    counts = noun_counts()
    ranked = sorted(((slip, c not in known, c[0] != w[0], -counts.get(c, 0)), c) for c, slip in cands)
    if len(ranked) > 1 and ranked[0][0] == ranked[1][0]:
        return None
    return ranked[0][1], ranked[0][0][0]


@lru_cache(maxsize=1)
def verb_lemmas() -> frozenset[str]:
    """Single-word verb lemmas of WordNet (empty when it is not installed)."""
    return frozenset(w for w in wordnet_heads()["index.verb"] if w.isalpha())


WORD_LISTS = (_noun_words, _compounds, _sense_counts, verb_lemmas)  # what Grounder.warm_up loads ahead


def _doubles(stem: str) -> bool:
    """A one-syllable stem ending consonant-vowel-consonant doubles its last letter before -ing/-ed
    ("swim" -> "swimming"), so "swiming" is not a form of it."""
    v = "aeiou"
    groups = sum(1 for k, ch in enumerate(stem) if ch in v and (k == 0 or stem[k - 1] not in v))
    return groups == 1 and len(stem) >= 3 and stem[-1] not in v + "wxy" and stem[-2] in v and stem[-3] not in v


def verb_form(w: str) -> bool:
    """ "pointing", "parked", "stopped", "placing", "seeing": a regular -ing/-ed form of a WordNet verb (not
    "seaing" from the noun "sea", nor "swiming", nor "revolveing")."""
    verbs = verb_lemmas()
    for end in ("ing", "ed"):
        if w.endswith(end) and len(w) > len(end) + 2:
            stem = w[:-len(end)]
            keeps_e = stem.endswith("e") and (end == "ed" or not stem.endswith(("ee", "ye", "oe")))
            if stem in verbs and not _doubles(stem) and not keeps_e or stem + "e" in verbs:
                return True
            if len(stem) > 2 and stem[-1] == stem[-2] and stem[:-1] in verbs:
                return True
    return False
