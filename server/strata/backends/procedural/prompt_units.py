"""The prompt reader's first pass: tokens (lower case, accents dropped), the camera phrase, and units --
each word or phrase classified (a noun read through the tables or WordNet, a count, a negator, a style,
a cue, a stop word, punctuation) for ``vocabulary.parse_prompt`` to interpret.
"""

from __future__ import annotations

import re
import unicodedata
from dataclasses import dataclass

from .prompt_words import CAMERA_PHRASES, CATEGORY_WORDS, EMPTY_WORDS, INDOOR_CUES, KINDS_ALL, NEGATORS, NUMBERS, OBJECT_WORDS, OUTDOOR_CUES, PHRASES, SCENE_TYPES, STOPWORDS, STYLES
from .wordnet import WordNetMissing


def _camera_phrase(words: list[str]) -> tuple[str | None, str | None, set[int]]:
    """The first camera phrase in prompt order (longest at a position wins): class, phrase, its word indices."""
    phrases = sorted(((ph, cls) for cls, phs in CAMERA_PHRASES.items() for ph in phs), key=lambda x: -len(x[0]))
    for i in range(len(words)):
        for ph, cls in phrases:
            if tuple(words[i:i + len(ph)]) == ph:
                return cls, " ".join(ph).replace(" s ", "'s "), set(range(i, i + len(ph)))
    return None, None, set()


def _tokens(prompt: str) -> list[str]:
    """Lower-case words, digits and clause punctuation; accents dropped (café -> cafe, piñata -> pinata)."""
    plain = unicodedata.normalize("NFKD", prompt.lower())
    plain = "".join(c for c in plain if not unicodedata.combining(c))
    return re.findall(r"[a-z]+|\d+|[,.;:!?()]", plain)


@dataclass
class _Unit:
    kind: str  # "noun" | "count" | "neg" | "free" | "empty" | "cue" | "style" | "stop" | "punct" | "camera" | "word"
    start: int
    end: int  # exclusive token index
    text: str
    role: str = ""  # nouns: kind / scene / category / person / not_buildable / abstract / unknown
    target: str | None = None
    via: tuple[str, ...] = ()
    source: str = ""  # "vocabulary" or "wordnet"
    plural: bool = False
    value: object = None
    category: tuple[str, ...] = ()
    what: str = ""


def _lookup(word: str, tables: dict[str, tuple[str, str]]) -> tuple[str, str] | None:
    if word in tables:
        return tables[word]
    try:
        lemmas = _wordnet().wn.lemmas(word)
    except WordNetMissing:
        lemmas = [word[:-1]] if word.endswith("s") else []
    for lemma in lemmas + [word[:-1]] * word.endswith("s") + [word[:-2]] * word.endswith("es"):  # nightstands: not in WordNet
        if lemma in tables:
            return tables[lemma]
    return None


def _wordnet():
    from .words import mapper
    return mapper()


def _direct_tables() -> dict[str, tuple[str, str]]:
    table: dict[str, tuple[str, str]] = {}
    for k, ws in OBJECT_WORDS.items():
        for w in ws:
            table[w] = ("kind", k)
    for t, spec in SCENE_TYPES.items():
        for w in spec["words"]:
            table.setdefault(w, ("scene", t))
    return table


def _plural(word: str, lemma: str) -> bool:
    return word != lemma.replace(" ", "_") and (word.endswith("s") or word.endswith("i") or word in ("people", "children", "men", "women", "geese", "mice"))


def _units(tokens: list[str], camera_idx: set[int]) -> list[_Unit]:
    direct = _direct_tables()
    word_to_style = {w: s for s, ws in STYLES.items() for w in ws}
    units: list[_Unit] = []
    i = 0
    while i < len(tokens):
        tok = tokens[i]
        if i in camera_idx:
            units.append(_Unit("camera", i, i + 1, tok))
            i += 1
            continue
        if not tok[0].isalnum():
            units.append(_Unit("punct", i, i + 1, tok))
            i += 1
            continue
        # a phrase of two or three words: the tables' own, else WordNet's (taken only where it means a thing)
        taken = False
        for n in (3, 2):
            seq = tokens[i:i + n]
            if len(seq) < n or any(not w.isalpha() or w in NEGATORS or j in camera_idx for j, w in enumerate(seq, i)):
                continue
            if seq[0] in NUMBERS or seq[-1] in STOPWORDS - {"room"}:
                continue
            key = "_".join(seq)
            if key in PHRASES:
                role, target = PHRASES[key]
                units.append(_Unit("noun", i, i + n, " ".join(seq), role, target, (), "vocabulary", key.endswith("s")))
                taken = True
                break
            try:
                m = _wordnet().meaning(key)
            except WordNetMissing:
                break
            if m.role in ("kind", "scene", "category", "not_buildable", "person"):
                units.append(_Unit("noun", i, i + n, " ".join(seq), m.role, m.target, m.via, "wordnet", _plural(key, m.lemma),
                                   category=m.category, what=m.what))
                taken = True
                break
        if taken:
            i = units[-1].end
            continue
        if tok.isdigit():
            units.append(_Unit("count", i, i + 1, tok, value=int(tok)))
        elif tok == "free" and units and units[-1].kind == "noun":
            units.append(_Unit("free", i, i + 1, tok))
        elif tok in NEGATORS:
            units.append(_Unit("neg", i, i + 1, tok))
            if tok == "nothing":
                units.append(_Unit("empty", i, i + 1, tok))
        elif tok in EMPTY_WORDS:
            units.append(_Unit("empty", i, i + 1, tok))
        elif tok in NUMBERS:
            units.append(_Unit("count", i, i + 1, tok, value=NUMBERS[tok]))
        elif tok in OUTDOOR_CUES or tok in INDOOR_CUES or (tok == "open" and i + 1 < len(tokens) and tokens[i + 1] in OUTDOOR_CUES | {"air"}):
            units.append(_Unit("cue", i, i + 1, tok, value="indoor" if tok in INDOOR_CUES else "outdoor"))
        else:
            hit = _lookup(tok, direct)
            style = word_to_style.get(tok)
            if style is not None:
                units.append(_Unit("style", i, i + 1, tok, value=style))
            if hit is not None and not (tok == "coffee" and i + 1 < len(tokens) and tokens[i + 1] == "table"):
                role, target = hit
                lemma = tok if tok in direct else next((w for w in (_safe_lemmas(tok)) if w in direct), tok)
                units.append(_Unit("noun", i, i + 1, tok, role, target, (lemma,) if lemma != tok else (), "vocabulary",
                                   tok not in direct or (tok.endswith("s") and tok[:-1] in direct) or tok in ("cacti", "shelves", "snowmen")))
            elif style is not None:
                pass
            elif tok in ("room", "rooms"):  # a room of no named type: indoors, the default room
                units.append(_Unit("noun", i, i + 1, tok, "scene", "room", (), "vocabulary", tok == "rooms"))
            elif tok in STOPWORDS:
                units.append(_Unit("stop", i, i + 1, tok))
            elif tok in CATEGORY_WORDS:
                kinds = CATEGORY_WORDS[tok]
                units.append(_Unit("noun", i, i + 1, tok, "category", None, (tok,), "vocabulary", True,
                                   category=tuple(KINDS_ALL if kinds == ("*",) else kinds)))
            else:
                try:
                    m = _wordnet().meaning(tok)
                except WordNetMissing:
                    m = None
                if m is None or m.role in ("unknown", "abstract"):
                    units.append(_Unit("word", i, i + 1, tok, m.role if m else "unknown"))
                else:
                    units.append(_Unit("noun", i, i + 1, tok, m.role, m.target, m.via, "wordnet", _plural(tok, m.lemma),
                                       category=m.category, what=m.what))
        i += 1
    return units


def _safe_lemmas(word: str) -> list[str]:
    try:
        return _wordnet().wn.lemmas(word)
    except WordNetMissing:
        return []


def _under(specific: str, general: str) -> bool:
    """Is kind ``specific`` a kind of ``general`` in WordNet (palm under tree)?"""
    try:
        from .words import KIND_ANCHORS
        m = _wordnet()
    except WordNetMissing:
        return False
    general_offs = {m._sense(s) for s in KIND_ANCHORS[general]}
    return any(general_offs & set(m.wn.ancestors(m._sense(s))) for s in KIND_ANCHORS[specific])
