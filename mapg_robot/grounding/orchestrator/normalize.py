"""Text -> tokens: lower case, contractions, possessives, units glued to numbers, fractions,
run-together words, and spelling correction of the closed-class words (predicates, units,
numbers, verbs) and of words that are no English word but one slip from a noun (`spelling.py`);
real words are left for the Grounding Agent's fuzzy matching, and names ("by Hana's desk") alone.
"""

from __future__ import annotations

import re
import unicodedata
from functools import lru_cache

from mapg_robot.grounding.orchestrator import lexicon as lx
from mapg_robot.grounding.orchestrator.spelling import noun_typo, verb_form, verb_lemmas, wordnet_heads  # noqa: F401

_UNICODE = {"’": "'", "‘": "'", "`": "'", "´": "'", "′": "'", "“": '"', "”": '"', "″": '"', "–": " - ", "—": " - ",
            "‑": "-", "−": "-", "½": " 1/2 ", "¼": " 1/4 ", "¾": " 3/4 ", "⅓": " 1/3 ", "…": " ", "×": " x ",
            "\u00a0": " "}
_DISFLUENCIES = {"um", "uh", "uhm", "umm", "erm", "er", "hmm", "hm", "ehm", "uhh", "umh"}
_PARTICLE = r"(?:in|out|up|off|on|through|by|over|down)"
_TOKEN = re.compile(rf"\d+/\d+|\d+(?:\.\d+)?|\.\d+|[^\W\d_]+-{_PARTICLE}\b(?=\s+[a-z])|[^\W\d_]+|'s|[,;:.?!]")
_DIRS = "left|right|front|back|rear|side|own|north|south|east|west"
_SUBS: list[tuple[re.Pattern[str], str]] = [(re.compile(p), r) for p, r in (
    (r"(\d)\s*(?:'|′)(?!s\b)", r"\1 ft "),               # 3' -> 3 ft
    (r'(\d)\s*"', r"\1 in "),                              # 6" -> 6 in
    (r"\bt\.\s?v\b\.?", "tv"),
    (r"\b(approx|appr|ca|abt|st|nr|esp|vs)\.(?=\s*\S)", r"\1"),
    (r"(\d\s*)(ft|in|yd|yds|cm|mm|mtrs?|m)\.(?=\s*\S)", r"\1\2"),
    (r"(\d)\s*-\s*(\d)", r"\1 to \2"),                     # 2-3 m -> 2 to 3 m
    (r"(?:^|\s)-+(?=\s|$)", " , "),                          # a dash between spaces sets off an aside
    (r"(\d),(\d)", r"\1.\2"),                              # 1,5 m -> 1.5 m
    (r"\b(what|where|that|there|here|who|which|how)'s\b", r"\1 is"),
    (rf"\bit'?s\s+(?=(?:{_DIRS})\b)", "its "),             # "it's left" -> "its left"
    (r"\bit's\b", "it is"), (r"\blet's\b", "let us"), (r"\bcan't\b", "can not"), (r"\bwon't\b", "will not"),
    (r"\bshan't\b", "shall not"), (r"n't\b", " not"), (r"'re\b", " are"), (r"'m\b", " am"),
    (r"'d\b", " would"), (r"'ll\b", " will"), (r"'ve\b", " have"),
    (r"(\w)'s(?=\s+(?:been|being|going|gone|got|gotten|just|already|still|always|never|not|coming|asked|doing|getting|"
     r"having|sleeping|resting|working|cooking|playing|had|done|due|on|in|at|under|over|near|next|behind|beside|"
     r"outside|inside|by|up|down|off|out|asleep|awake|away|upstairs|downstairs|home|here|there)\b)",
     r"\1 is"),                                              # "Mum's resting in", "the baby's asleep": a verb
    (r"(\w)'s(?=\s+[a-z]{3,}ing\s+(?:in|on|at|by|near|with|to|the|a|an|his|her|my|our|their|up|down|out|over)\b)",
     r"\1 is"),                                               # "Grandpa's reading in the study"
    (r"(\w)'s\b", r"\1 's"), (r"(\w)s'(?=\s|$)", r"\1s 's"),
    (r"\b(\d+(?:\.\d+)?|one|two|three|four|five|six|seven|eight|nine|ten|twenty|thirty|fifty)[- ]?ish\b",
     r"about \1"),                                        # "two-ish meters" -> about two meters
    (r"\b(?:to|too)\s+(?!foot\s+of\b|feet\s+of\b)(?=(?:meters?|metres?|feet|foot|inches|yards|centimet(?:er|re)s)\b)",
     "two "),                                               # speech: "to meters" (not "to foot of the bed")
    (r"\bfor\s+(?=(?:meters?|metres?|feet|inches|yards|centimet(?:er|re)s)\b)", "four "),
    (r"\b(?:two|too)\s+(?=(?:the|my|your|his|her|its|their)\b)", "to "),                   # speech: "go two the"
    (r"\b(the|to)\s+(?:write|rite|wright)\b", r"\1 right"),                               # speech: "to the write of"
    (r"\bbtw\b(?=(?:\s+[a-z]+){1,3}\s+(?:and|&)\s)", " between "),          # terse "go btw sofa and tv"
    (r"\bnr\b(?!\s*\.?\s*\d)(?=\s+[a-z])", " near "),                       # "go nr window" (not "bed nr 3")
    (r"\bobjs?\b", " object "), (r"\bb/w\b", " between "), (r"@", " at "), (r"(?<=[a-z] )\+(?= ?[a-z])", " and "),    # terse: "b/w", "@", "+"
    (r"\b[lL](?= of\b)", "left"), (r"\b[rR](?= of\b)", "right"),                          # "1m L of desk"
    (r"~", " about "), (r"&", " and "), (r"\bw/", " with "), (rf"[_/\\](?!\d)|-(?!\d|{_PARTICLE}\b\s+[a-z])", " "), (r"(?<!\d)/", " "),
    (r"(\d)([a-z])", r"\1 \2"), (r"([a-z])(\d)", r"\1 \2"),
)]
_ORDINAL_WORDS = ("zeroth", "first", "second", "third", "fourth", "fifth", "sixth", "seventh", "eighth", "ninth",
                  "tenth", "eleventh", "twelfth", "thirteenth", "fourteenth", "fifteenth", "sixteenth", "seventeenth",
                  "eighteenth", "nineteenth", "twentieth")
_ORDINAL = re.compile(r"\b(\d+)(?:st|nd|rd|th)\b")


def _ordinal(m: re.Match[str]) -> str:
    n = int(m.group(1))
    return f" {_ORDINAL_WORDS[n]} " if n < len(_ORDINAL_WORDS) else " last "


@lru_cache(maxsize=1)
def closed_words() -> frozenset[str]:
    """Every word of the lexicon's phrase tables (predicates, cues, fillers, conjunctions, ...)."""
    return frozenset(_closed_words())


def _closed_words() -> set[str]:
    words: set[str] = set()
    groups = [lx.PRED_PHRASES, lx.BARE_DIRECTIONS, lx.POSSESSIVE_DIRS, lx.RELATIVE_CUES, lx.INTRINSIC_VIEW_NOUNS,
              lx.INTRINSIC_FIXED, lx.VAGUE_QUANTITIES, lx.HEDGES_BEFORE, lx.HEDGES_AFTER, lx.EXACT_BEFORE,
              lx.PREAMBLES, lx.FILLERS, lx.CONJUNCTIONS, lx.AT_DISTANCE_PHRASES, lx.VIEWER_WORDS]
    for g in groups:
        for ph in g:
            words.update(ph)
    words |= set(lx.UNITS) | set(lx.NUMBER_WORDS) | set(lx.MULTIPLIERS) | set(lx.FRACTION_WORDS)
    words |= lx.NAV_VERBS | lx.THEME_VERBS | set(lx.GERUNDS) | lx.COPULAS | lx.RELATIVE_PRONOUNS | lx.FILLER_NOUNS
    words |= lx.TARGET_NOUNS | {w for d in lx.DETERMINERS for w in d.split()} | {"what", "which", "where", "object"}
    return {w for w in words if w.isalpha() and len(w) >= 3 and w not in ("tha", "teh")}


CLOSED: frozenset[str] = frozenset(_closed_words())
#: Words that are never "corrected": closed-class words, nouns, attributes, and common English words.
PROTECTED: frozenset[str] = CLOSED | frozenset(lx.NOUNS | lx.ATTRIBUTES | lx.ROOM_WORDS | set(lx.ORDINALS)) | frozenset(
    "what which where when why how who whom whose there here this that these those with without into out his her "
    "him she they their them you your yours mine our ours its was were has have had will shall may might must "
    "should would could can cannot not no yes also very much many more most less least too than then thus hence "
    "ever never always often again still yet only even just about above across after against along among around "
    "because before below beneath beside between beyond down during except inside near off onto outside over past "
    "since through throughout toward under until upon within without bit lot lots kind sort type way want need "
    "like look see find know think tell ask let make take give hold keep turn face open close pick grab fetch "
    "clean wash cook watch read sit lie lay sleep eat drink wait home spot hat ear tap top rest test best fast "
    "last west east lift night sight light might fight bright height weight tight right left lest nest vest "
    "yeah yep nope thanks thank hey hello hi name names named identify list show tell give pick select choose "
    "same some come came done gone goes went game gate late rate date mate male sale tale note vote nose rose "
    "hose pose lose dose home hole pole role sole mole rope hope cope tape cape shape grape wine fine line mine "
    "pine nine dine vine time lime dime mile tile pile file bite kite site white write quite quiet diet riot "
    "cold bold gold hold fold told sold mold cord word work fork form norm storm warm farm harm arm army "
    "art part cart dart mart start smart star scar car bar far jar tar war ward card hard yard board hoard "
    "then than that what whom whose when went want wand wind kind mind bind find hind rind wild mild child "
    "bell ball call fall hall mall tall wall well sell tell fell cell dell yell fill hill kill mill pill till "
    "will bill gill sill dull full pull bull hull null gull cup pup pun fun gun run sun bun nun ton son won "
    "one bone cone done gone lone none tone zone hone phone stone shone alone atone drone throne ozone clone "
    "wet bet get jet let met net pet set vet yet debt text next best rest test west vest nest pest lest zest "
    "cut but hut nut put rut gut shut what chat that flat slat spat stat brat drat gnat mat hat cat bat fat "
    "pat rat sat vat oat eat beat feat heat meat neat peat seat teat treat great sweat wheat cheat "
    "dog fog hog log bog cog jog frog clog blog smog jug mug bug hug rug tug dug lug plug slug snug drug "
    "pen ten hen den men when then zen glen them stem gem hem items item been were had having did done does "
    "going gone isn aren wasn weren hasn haven hadn doesn didn won wouldn couldn shouldn mustn".split())
def _correctable() -> frozenset[str]:
    """Targets of spelling correction: spatial words, units, numbers, hedges, verbs — not generic words."""
    words: set[str] = set()
    for g in (lx.PRED_PHRASES, lx.BARE_DIRECTIONS, lx.POSSESSIVE_DIRS, lx.RELATIVE_CUES, lx.INTRINSIC_VIEW_NOUNS,
              lx.AT_DISTANCE_PHRASES):
        for ph in g:
            words.update(ph)
    words |= set(lx.UNITS) | set(lx.NUMBER_WORDS) | set(lx.FRACTION_WORDS) | lx.NAV_VERBS | lx.THEME_VERBS
    words |= {"couple", "few", "several", "about", "around", "roughly", "approximately", "approx", "nearly",
              "almost", "the", "what", "where", "which", "object", "please", "meter", "meters", "metre", "metres"}
    return frozenset(w for w in words if w.isalpha() and len(w) >= 3) - {"and", "but", "most", "than", "hand"}


CORRECTABLE = _correctable()


@lru_cache(maxsize=1)
def english_words() -> frozenset[str]:
    """Single-word lemmas of Debian's WordNet index files and their irregular forms ("stood", "lay",
    "shelves"; empty when absent): real words such as "tree" or "lock" are never "corrected" to "three" or
    "look". Loaded on first need only (`spelling.wordnet_heads`)."""
    return frozenset(w for ws in wordnet_heads().values() for w in ws if w.isalpha())


def _is_english(w: str) -> bool:
    eng = english_words()
    return w in eng or (w.endswith("s") and (w[:-1] in eng or (w.endswith("es") and w[:-2] in eng)
                                             or (w.endswith("ies") and w[:-3] + "y" in eng))) or _inflected(w, eng)


def _inflected(w: str, eng: frozenset[str]) -> bool:
    """ "pointing", "parked", "stopped": a verb form of a WordNet verb (`spelling.verb_form`); without
    WordNet's verb index, of any WordNet word."""
    if verb_lemmas():
        return verb_form(w)
    for end in ("ing", "ed"):
        if w.endswith(end) and len(w) > len(end) + 2:
            stem = w[:-len(end)]
            if stem in eng or stem + "e" in eng or len(stem) > 2 and stem[-1] == stem[-2] and stem[:-1] in eng:
                return True
    return False


_PRIORITY = ("the", "right", "left", "front", "behind", "next", "near", "between", "towards", "meter", "meters",
             "metres", "feet", "foot", "inches", "about", "from", "what", "which", "where")


def _deletes(w: str) -> set[str]:
    return {w[:i] + w[i + 1:] for i in range(len(w))}


@lru_cache(maxsize=1)
def _delete_index() -> dict[str, tuple[str, ...]]:
    idx: dict[str, set[str]] = {}
    for c in CORRECTABLE:
        for k in _deletes(c) | {c}:
            idx.setdefault(k, set()).add(c)
    return {k: tuple(sorted(v)) for k, v in idx.items()}


def osa_distance(a: str, b: str) -> int:
    """Optimal-string-alignment edit distance (insert, delete, substitute, swap two neighbours)."""
    prev2: list[int] = []
    prev = list(range(len(b) + 1))
    for i in range(1, len(a) + 1):
        cur = [i] + [0] * len(b)
        for j in range(1, len(b) + 1):
            cost = 0 if a[i - 1] == b[j - 1] else 1
            cur[j] = min(prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + cost)
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                cur[j] = min(cur[j], prev2[j - 2] + 1)
        prev2, prev = prev, cur
    return prev[len(b)]


class FuzzyIndex:
    """Words within a small edit distance of a query, via a delete-one index (no full scan)."""

    def __init__(self, words: frozenset[str] | set[str]):
        self._idx: dict[str, set[str]] = {}
        for c in words:
            for k in _deletes(c) | {c}:
                self._idx.setdefault(k, set()).add(c)

    def near(self, w: str, max_dist: int = 1) -> list[tuple[int, str]]:
        """(distance, word) pairs within max_dist (<= 2; distance-2 recall is partial), closest first."""
        keys = {w} | _deletes(w)
        cands: set[str] = set()
        for k in keys:
            cands |= self._idx.get(k, set())
        return sorted((d, c) for c in cands if (d := osa_distance(w, c)) <= max_dist)


def _is_transposition(a: str, b: str) -> bool:
    return len(a) == len(b) and sorted(a) == sorted(b) and sum(x != y for x, y in zip(a, b)) == 2


def correct_word(w: str, noun_slot: bool = False) -> str:
    """A closed-class word one edit away from an unknown token ("teh" -> "the", "rigth" -> "right"), else
    the noun it is a typo of (`spelling.py`), else w. A noun reached by a likelier slip wins over
    a closed-class word ("bnch": bench, not inch), and by as likely a one after a determiner (`noun_slot`:
    "the halway" is the hallway)."""
    if len(w) < 3 or not w.isalpha() or w in PROTECTED or (w.endswith("s") and w[:-1] in PROTECTED):
        return w
    idx = _delete_index()
    cands: set[str] = set(idx.get(w, ()))
    for d in _deletes(w):
        cands.update(idx.get(d, ()))
    best: list[tuple[int, int, int, str]] = []
    for c in cands:
        if len(c) < 3 or osa_distance(w, c) != 1:
            continue
        swap = _is_transposition(w, c)
        if len(w) == 3 and not (swap or len(c) > len(w)):
            continue
        prio = _PRIORITY.index(c) if c in _PRIORITY else len(_PRIORITY)
        best.append((0 if swap else 1, 0 if c[0] == w[0] else 1, prio, c))
    if _is_english(w):
        return w
    noun = noun_typo(w)
    if best:
        closed = min(best)
        slip = 0 if closed[0] == 0 or len(closed[3]) > len(w) else 1
        return noun[0] if noun and (noun[1] < slip or noun_slot and noun[1] == slip) else closed[3]
    return (noun[0] if noun else None) or _swapped(w) or _correct_noun(w)


def _swapped(w: str) -> str | None:
    """An unknown word of five letters or more that is an English word with two neighbouring letters swapped,
    in exactly one way ("meetnig" -> "meeting", "recpetion" -> "reception"); else None."""
    if len(w) < 5:
        return None
    words = {c for k in range(len(w) - 1) if (c := w[:k] + w[k + 1] + w[k] + w[k + 2:]) != w and _is_english(c)}
    return words.pop() if len(words) == 1 else None


@lru_cache(maxsize=1)
def _noun_index() -> FuzzyIndex:
    return FuzzyIndex({n for n in lx.NOUNS if len(n) >= 4 and n.isalpha()})


def _correct_noun(w: str) -> str:
    """An unknown word one edit (two for long words) from exactly one known noun: "wardrope" -> "wardrobe"."""
    if len(w) < 5 or w in lx.MERGED or w in lx.SEAT_WORDS:
        return w
    near = [(d, c) for d, c in _noun_index().near(w, 1 if len(w) <= 6 else 2) if c[0] == w[0]]
    if not near or len(near) > 1 and near[0][0] == near[1][0]:
        return w
    return near[0][1]


def normalize_text(text: str) -> str:
    s = unicodedata.normalize("NFKC", "".join(_UNICODE.get(ch, ch) for ch in text))
    s = re.sub(r"\bL\s*[- ]?\s*(shaped|shape)\b", r"l shaped", s)
    s = _ORDINAL.sub(_ordinal, s.lower())
    for pat, rep in _SUBS:
        s = pat.sub(rep, s)
    return s


_NOUN_SLOT = {"the", "a", "an", "my", "your", "his", "her", "our", "their", "this", "that", "its"}
_NAME = re.compile(r"\b(\w+,?) (?=([A-Z][a-z]+))")


def _names(text: str) -> set[str]:
    """Capitalised words inside a sentence ("by Hana's desk", "ask Mrs Okafor"): names, not typos."""
    words = re.findall(r"[A-Za-z]+", text)
    if sum(w[0].isupper() for w in words) * 2 > len(words):     # Title Case Or SHOUTING: no names to tell
        return set()
    return {m.group(2).lower() for m in _NAME.finditer(text) if m.group(1).lower() not in _NOUN_SLOT}


def tokenize(text: str, correct: bool = True) -> list[str]:
    """Normalised tokens of a command; numbers stay digit strings ("2", "1.5", "1/2")."""
    out: list[str] = []
    names = _names(text)
    for tok in _TOKEN.findall(normalize_text(text)):
        if tok in _DISFLUENCIES:
            continue
        if tok.startswith(".") and len(tok) > 1:
            tok = "0" + tok
        rep = lx.MERGED.get(tok)
        if rep is None and correct and tok not in names:
            c = correct_word(tok, noun_slot=bool(out) and out[-1] in _NOUN_SLOT)
            rep = lx.MERGED.get(c, c)
        out.extend((rep or tok).split())
    for k in range(1, len(out) - 1):             # "the tap's leaking again": "'s" before a verb form is "is"
        nxt = out[k + 2] if k + 2 < len(out) else None
        if out[k] == "'s" and out[k + 1].endswith("ing") and len(out[k + 1]) > 4 and out[k + 1] not in lx.NOUNS and \
                (nxt is None or nxt not in lx.NOUNS and nxt not in lx.ROOM_WORDS and nxt != "room"):
            out[k] = "is"
        elif out[k] == "'s" and (nxt is None or nxt in (",", ".", ";", "!", "so", "and", "but", "again", "now")) and \
                _adjective(out[k + 1]):
            out[k] = "is"                        # "the delivery's late, so ...", "the kettle's hot"
    while out and out[-1] in (".", "?", "!", ",", ";", ":"):
        out.pop()
    return out


def _adjective(w: str) -> bool:
    """A word that says how something is, not what ("late", "hot", "broken"): an adjective with no noun sense, or
    one of the word lists' attributes that is no noun of them."""
    from mapg_robot.grounding.orchestrator.wn_nouns import adjective_only

    return w.isalpha() and w not in lx.NOUNS and (w in lx.ATTRIBUTES or adjective_only(w))
