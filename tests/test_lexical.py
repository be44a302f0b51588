"""Label similarity tiers, colour words, free attribute words and the WordNet loader."""

from __future__ import annotations

from pathlib import Path

import pytest

from mapg_robot.grounding import lexical, wordnet
from mapg_robot.grounding.lexical import ABSENT_BELOW, label_match, label_similarity

sim = label_similarity


@pytest.fixture
def no_wordnet(monkeypatch: pytest.MonkeyPatch, tmp_path):
    """WordNet that fails to load (a broken or missing install)."""

    def broken(root: str, nouns_only: bool = True):
        raise OSError("simulated: data.noun unreadable")

    monkeypatch.setattr(wordnet, "load_reader", broken)
    monkeypatch.setenv("MAPG_CACHE_DIR", str(tmp_path))  # no cache: the reader must be loaded
    wordnet.reset()
    yield
    monkeypatch.undo()
    wordnet.reset()


def test_exact_is_one_and_normalised() -> None:
    assert sim("chair", "chair") == 1.0
    assert sim("Trash_Can", "trash can") == 1.0
    assert sim("two seater sofa", "2 seater sofa") == 1.0
    assert sim("L-shaped sofa", "L shaped sofa") == 1.0
    assert sim("the fridge", "fridge") == 1.0


@pytest.mark.parametrize("head,label", [("chairs", "chair"), ("shelves", "shelf"), ("trash cans", "trash can"),
                                        ("couches", "couch"), ("boxes", "box"), ("book shelf", "bookshelf"),
                                        ("bath tub", "bathtub")])
def test_lemma_plural_and_spacing(head: str, label: str) -> None:
    assert label_match(head, label).tier == "lemma"
    assert sim(head, label) == lexical.LEMMA


@pytest.mark.parametrize("head,label", [("sofa", "couch"), ("couch", "sofa"), ("tv", "television"),
                                        ("fridge", "refrigerator"), ("trash can", "garbage bin"),
                                        ("trash can", "waste basket"), ("garbage bin", "waste basket"),
                                        ("bathtub", "tub"), ("bike", "bicycle"), ("wardrobe", "closet")])
def test_synonyms(head: str, label: str) -> None:
    assert sim(head, label) == lexical.SYNONYM
    assert lexical.SYNONYM < lexical.LEMMA < lexical.EXACT


def test_synonym_beats_related_beats_unrelated() -> None:
    couch, armchair, fridge = sim("sofa", "couch"), sim("sofa", "armchair"), sim("sofa", "fridge")
    assert couch > armchair > fridge
    assert fridge == 0.0
    assert armchair < ABSENT_BELOW  # related, but "the sofa" is not an armchair: a near-miss only


def test_is_a_relations_rank_below_synonyms() -> None:
    specific = sim("chair", "armchair")  # an armchair is a chair
    general = sim("armchair", "chair")  # a chair need not be an armchair
    assert ABSENT_BELOW < general < specific < lexical.SYNONYM
    assert ABSENT_BELOW < sim("chair", "office chair") < lexical.SYNONYM


def test_node_synonyms_count_but_below_the_label() -> None:
    syns = ("loveseat", "small sofa", "couch", "sofa")
    assert sim("loveseat", "2 seater sofa", syns) > ABSENT_BELOW
    assert sim("sofa", "2 seater sofa", syns) < sim("sofa", "sofa")
    assert label_match("sofa", "2 seater sofa", syns).tier == "synonym"


@pytest.mark.parametrize("fine", ["sofa", "chair", "armchair", "bar stool", "couch", "office chair"])
def test_coarse_seating_both_directions(fine: str) -> None:
    down, up = sim("seating", fine), sim(fine, "seating")
    for s in (down, up):
        assert ABSENT_BELOW <= s < lexical.COMPOUND_SPECIFIC
    assert sim("seating", "fridge") == 0.0 and sim("fridge", "seating") == 0.0


@pytest.mark.parametrize("fine,coarse", [("cabinet", "storage"), ("wardrobe", "storage"), ("fridge", "appliance"),
                                         ("dishwasher", "appliance"), ("trash can", "box"), ("door", "door"),
                                         ("coffee table", "table"), ("bed", "furniture"), ("desk", "table")])
def test_coarse_label_spaces_match_plausibly(fine: str, coarse: str) -> None:
    s = sim(fine, coarse)
    assert ABSENT_BELOW <= s <= 1.0
    if fine != coarse:
        assert s < lexical.SYNONYM


def test_compound_nouns_are_related_not_equal() -> None:
    assert lexical.COMPOUND_GENERAL <= sim("bar stool", "stool") < lexical.SYNONYM
    assert lexical.COMPOUND_GENERAL <= sim("stool", "bar stool") < lexical.SYNONYM
    assert sim("stool", "bar stool") > sim("bar stool", "stool")  # a bar stool is a stool
    assert ABSENT_BELOW < sim("table", "coffee table") < 1.0
    assert sim("tv", "tv stand") < ABSENT_BELOW  # a tv stand is not a tv
    assert sim("kitchen", "kitchen island") < ABSENT_BELOW
    assert sim("stool", "toilet") < ABSENT_BELOW  # WordNet's third sense of "stool" is not used


@pytest.mark.parametrize("typo,label,syns", [("refrigirator", "fridge", ("refrigerator", "freezer")),
                                             ("refrigirator", "fridge", ()), ("bycicle", "bicycle", ()),
                                             ("chiar", "chair", ()), ("microwvae", "microwave", ()),
                                             ("dishwsher", "dishwasher", ())])
def test_typos_match_fuzzily(typo: str, label: str, syns: tuple[str, ...]) -> None:
    m = label_match(typo, label, syns)
    assert m.tier == "fuzzy"
    assert ABSENT_BELOW <= m.score <= lexical.FUZZY_MAX < lexical.COARSE_GENERAL


def test_no_fuzzy_for_real_words() -> None:
    assert sim("sofa", "safe") == 0.0
    assert sim("bed", "bad") == 0.0


def test_generic_referent_matches_weakly() -> None:
    assert ABSENT_BELOW <= sim("object", "chair") < lexical.COARSE_GENERAL


def test_room_labels() -> None:
    assert lexical.room_label("lounge") == "living room"
    assert lexical.room_label("the kitchen") == "kitchen"
    assert lexical.room_label("sofa") is None


def test_color_neighbourhoods() -> None:
    cs = lexical.color_similarity
    assert cs("grey", "gray") == 1.0 and cs("Gray", "grey") == 1.0
    for a, b in [("purple", "violet"), ("purple", "magenta"), ("violet", "magenta"), ("beige", "tan"),
                 ("grey", "silver")]:
        assert cs(a, b) >= lexical.COLOR_NEIGHBOUR, (a, b)
    assert cs("purple", "violet") > cs("purple", "green")
    assert cs("brown", "brown") > cs("brown", "dark brown") > cs("brown", "white")
    assert cs("black", "white") < 0.05


def test_classify_attribute() -> None:
    c = lexical.classify_attribute
    assert c("purple") == ("color", "purple") and c("gray") == ("color", "grey")
    assert c("big")[0] == "size" and c("tallest")[0] == "size"
    assert c("on the right") == ("selector", "right") and c("rightmost") == ("selector", "right")
    assert c("nearest") == ("selector", "near")
    assert c("l shaped") == ("free", "l shaped") and c("2 seater")[0] == "free"


def test_text_matches_free_words() -> None:
    tm = lexical.text_matches
    assert tm("l shaped", ("L shaped sofa", "sectional sofa"))
    assert tm("L-shaped", ("L shaped sofa",))
    assert tm("two seater", ("2 seater sofa",)) and tm("2 seater", ("2 seater sofa",))
    assert tm("wooden", ("table", "wood"))
    assert not tm("l shaped", ("sofa", "couch", "3 seater sofa"))
    assert not tm("2 seater", ("sofa", "3 seater sofa"))


def test_lexnames_file_is_wordnet_30() -> None:
    lines = (Path(lexical.DATA_DIR) / "lexnames").read_text().splitlines()
    assert len(lines) == 45
    rows = [ln.split("\t") for ln in lines]
    assert all(len(r) == 3 and int(r[0]) == i for i, r in enumerate(rows))
    assert rows[6] == ["06", "noun.artifact", "1"] and rows[44] == ["44", "adj.ppl", "3"]


def test_wordnet_loads_from_system_data() -> None:
    wordnet.reset()
    if wordnet.find_root() is None:
        pytest.skip("no WordNet database on this machine (Debian package wordnet-base)")
    assert wordnet.available()
    st = wordnet.status()
    assert st.available and st.root and st.load_s is not None and st.load_s > 0
    assert wordnet.morphy("shelves") == "shelf"
    assert "couch" in wordnet.lemma_names("sofa")
    assert wordnet.ancestors("armchair").get("chair.n.01") == 1
    assert st.cache and st.cache.split()[0] in ("read", "written", "not", "off")
    if not st.cache.startswith("read"):  # built from nltk's reader over the system data
        import nltk

        assert st.root in nltk.data.path


def test_wordnet_unavailable_degrades(no_wordnet: None) -> None:
    assert not wordnet.available()
    st = wordnet.status()
    assert not st.available and st.error and "simulated" in st.error
    assert wordnet.noun_senses("chair") == () and wordnet.morphy("chairs") is None
    assert sim("sofa", "couch") == lexical.SYNONYM  # our tables
    assert sim("chairs", "chair") == lexical.LEMMA and sim("shelves", "shelf") == lexical.LEMMA
    assert ABSENT_BELOW < sim("chair", "armchair") < lexical.SYNONYM
    assert ABSENT_BELOW <= sim("seating", "sofa") < lexical.SYNONYM
    assert sim("refrigirator", "fridge") >= ABSENT_BELOW
    assert sim("sofa", "fridge") == 0.0


def test_wordnet_disabled_by_configuration() -> None:
    try:
        wordnet.configure(enabled=False)
        assert not wordnet.available()
        assert "disabled" in (wordnet.status().error or "")
        assert sim("tv", "television") == lexical.SYNONYM
    finally:
        wordnet.configure(enabled=True)


def test_a_node_synonym_naming_a_cousin_counts_as_a_kind() -> None:
    """A map's label table may list a broader group's name among a node's synonyms ("oven" on a
    microwave): when the lexicon knows the two as different things of one kind, that synonym
    scores as a kind (below a real oven's exact match), not as another name."""
    direct = lexical.label_match("oven", "microwave")
    via = lexical.label_match("oven", "microwave", ("microwave oven", "oven"))
    if direct.tier == "cousin":
        assert via.score == lexical.KIND_SPECIFIC and via.via == "oven"
    else:  # the lexicon relates them otherwise (no WordNet): the synonym rule as before
        assert via.score >= direct.score
    assert lexical.label_match("couch", "sofa", ("couch",)).score == lexical.SYNONYM  # real synonyms untouched
    assert lexical.label_match("stool", "bar stool", ("stool",)).score == 0.85  # compound: not a cousin
