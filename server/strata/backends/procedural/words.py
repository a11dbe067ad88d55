"""Nouns the generator's tables do not list, mapped through WordNet to what it can build.

A noun maps to an object kind or a scene type when one of its senses lies under that kind's (or type's)
anchor synsets in WordNet's hypernym tree (bookshelves -> bookshelf -> shelf; patio -> terrace; salt
flat -> flat -> plain); the nearest anchor over the first senses wins (cost = links + 0.6 x sense rank).
A noun above several kinds is a category (furniture, vehicle, vegetation: what "no furniture" removes).
A concrete noun that reaches no anchor is reported as not buildable, with what WordNet says it is.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

from .wordnet import WordNet, load

# anchors: WordNet lemma#sense (1-based, index order); the senses were read from WordNet 3.1's index
KIND_ANCHORS: dict[str, tuple[str, ...]] = {
    "sofa": ("sofa#1",), "armchair": ("armchair#1",), "chair": ("chair#1",), "table": ("table#2", "table#3"),
    "coffee_table": ("coffee_table#1",), "desk": ("desk#1",), "lamp": ("lamp#1", "lamp#2"), "table_lamp": ("table_lamp#1",),
    "bed": ("bed#1",), "nightstand": ("bedside#1",), "shelf": ("shelf#1", "bookcase#1"),
    "wardrobe": ("wardrobe#1", "chest_of_drawers#1", "cabinet#1"), "plant": ("plant#2", "flower#1"),
    "tv": ("television_receiver#1",), "rug": ("rug#1",), "counter": ("counter#1",), "fridge": ("refrigerator#1",),
    "stove": ("stove#1", "oven#1"), "stool": ("stool#1",), "vase": ("vase#1",), "painting": ("painting#1", "picture#1"),
    "tree": ("tree#1",), "pine": ("pine#1", "conifer#1"), "palm": ("palm#3",), "bush": ("bush#1",), "rock": ("rock#1",),
    "bench": ("bench#1",), "car": ("motor_vehicle#1",), "house": ("house#1", "building#1"), "tower": ("tower#1", "skyscraper#1"),
    "fence": ("fence#1",), "boat": ("boat#1", "ship#1"), "street_lamp": ("streetlight#1", "lamppost#1"),
    "hydrant": ("hydrant#2",), "trash_can": ("ashcan#1", "bin#1"), "umbrella": ("umbrella#1", "parasol#1"),
    "cactus": ("cactus#1",), "snowman": ("snowman#1",), "tent": ("tent#1",), "barrel": ("barrel#2",), "crate": ("crate#1", "box#1"),
    "fountain": ("fountain#1",), "mailbox": ("mailbox#1", "mailbox#2"), "statue": ("statue#1", "sculpture#1"),
}
SCENE_ANCHORS: dict[str, tuple[str, ...]] = {
    "living_room": ("living_room#1", "family_room#1"), "bedroom": ("bedroom#1", "dormitory#1"),
    "kitchen": ("kitchen#1", "restaurant#1", "cafe#1", "dining_room#1"),
    "office": ("office#1", "study#5", "library#1", "classroom#1", "workroom#1"),
    "street": ("street#1", "road#1", "city#1", "town#1", "plaza#1", "public_square#1"),
    "forest": ("forest#1", "forest#2", "park#1", "garden#1", "jungle#1"),
    "beach": ("beach#1", "shore#1", "sea#1", "ocean#1", "lake#1", "island#1", "body_of_water#1"),
    "mountains": ("mountain#1", "valley#1", "hill#1", "natural_elevation#1", "cliff#1"),
    "desert": ("desert#1", "dune#1"), "snowy_village": ("village#2",),
    "terrace": ("patio#1", "porch#1", "courtyard#1", "deck#4", "balcony#2", "yard#2", "backyard#1"),
    "plain": ("plain#1", "grassland#1", "field#1"),
}
GENERIC_ROOM = "room#1"  # any other room: built as the default room, said so
CONCRETE_LEX = {5: "an animal", 6: "a made thing", 13: "a food", 15: "a place", 17: "a natural thing", 18: "a person", 20: "a plant"}
MAX_LINKS = 7


@dataclass(frozen=True)
class Meaning:
    word: str  # as written (lower case)
    lemma: str  # WordNet's base form ('' when WordNet does not know it)
    target: str | None  # a kind, a scene type, "room" (a room of no known type) or None
    role: str  # "kind" | "scene" | "category" | "person" | "not_buildable" | "abstract" | "unknown"
    via: tuple[str, ...] = ()  # the WordNet chain from the word's sense to the anchor
    category: tuple[str, ...] = ()  # the kinds under a category noun
    what: str = ""  # not buildable: what WordNet says it is ("a structure", gloss head)
    cost: float = 0.0


class Mapper:
    def __init__(self, wn: WordNet):
        self.wn = wn
        self.kind_of: dict[int, str] = {}
        self.scene_of: dict[int, str] = {}
        for table, out in ((KIND_ANCHORS, self.kind_of), (SCENE_ANCHORS, self.scene_of)):
            for target, specs in table.items():
                for spec in specs:
                    out[self._sense(spec)] = target
        self.room = self._sense(GENERIC_ROOM)
        self.person = self._sense("person#1")
        self.physical = self._sense("physical_entity#1")
        # the kinds below each synset (categories: furniture, vehicle, vegetation ...)
        self.below: dict[int, set[str]] = {}
        for off, kind in self.kind_of.items():
            for anc in wn.ancestors(off):
                self.below.setdefault(anc, set()).add(kind)

    def _sense(self, spec: str) -> int:
        lemma, _, n = spec.partition("#")
        offsets = self.wn.index.get(lemma)
        if not offsets or int(n) > len(offsets):
            raise KeyError(f"WordNet anchor {spec!r} is not in the database")
        return offsets[int(n) - 1]

    def _chain(self, start: int, goal: int) -> tuple[str, ...]:
        """Names from ``start`` up to ``goal`` along a shortest chain of hypernym links (breadth first)."""
        parent: dict[int, int | None] = {start: None}
        frontier = [start]
        while frontier and goal not in parent:
            frontier = [h for off in frontier for h in self.wn.synset(off).hypernyms if h not in parent and not parent.setdefault(h, off) is None]
        names, here = [], goal
        while here is not None:
            names.append(self.wn.synset(here).name)
            here = parent.get(here)
        return tuple(reversed(names))

    @lru_cache(maxsize=8192)
    def meaning(self, word: str) -> Meaning:
        lemmas = self.wn.lemmas(word)
        if not lemmas:
            return Meaning(word, "", None, "unknown")
        senses = self.wn.synsets(word)
        best: tuple[float, str, str, int, int] | None = None  # cost, role, target, sense offset, anchor
        for rank, s in enumerate(senses[:6]):
            if s.lex_file == 18 and rank > 0:  # people named like things (Tree the actor, Bush the president)
                continue
            anc = self.wn.ancestors(s.offset)
            for off, d in anc.items():
                if d > MAX_LINKS:
                    continue
                for role, table in (("kind", self.kind_of), ("scene", self.scene_of)):
                    if off in table:
                        cost = d + 0.6 * rank
                        if best is None or cost < best[0]:
                            best = (cost, role, table[off], s.offset, off)
            if self.room in anc and (best is None or anc[self.room] + 2 + 0.6 * rank < best[0]):
                best = (anc[self.room] + 2 + 0.6 * rank, "scene", "room", s.offset, self.room)
        lemma = lemmas[0].replace("_", " ")
        if best is not None and best[0] <= MAX_LINKS:
            cost, role, target, start, goal = best
            return Meaning(word, lemma, target, role, self._chain(start, goal), cost=round(cost, 2))
        first = senses[0]
        for s in senses[:2]:  # a category: a noun above two or more kinds (furniture, vehicle, vegetation)
            kinds = self.below.get(s.offset, set())
            if len(kinds) >= 2:
                return Meaning(word, lemma, None, "category", (s.name,), tuple(sorted(kinds)))
        if lemmas[0] == "people" or self.person in self.wn.ancestors(first.offset):
            return Meaning(word, lemma, None, "person", (first.name,), what="a person")
        if first.lex_file in CONCRETE_LEX and self.physical in self.wn.ancestors(first.offset):
            parent = self.wn.synset(first.hypernyms[0]).name if first.hypernyms else CONCRETE_LEX[first.lex_file]
            return Meaning(word, lemma, None, "not_buildable", (first.name, parent), what=f"{'an' if parent[0] in 'aeiou' else 'a'} {parent}")
        return Meaning(word, lemma, None, "abstract", (first.name,))

    def is_noun(self, word: str) -> bool:
        return bool(self.wn.lemmas(word))


@lru_cache(maxsize=1)
def mapper() -> Mapper:
    return Mapper(load())
