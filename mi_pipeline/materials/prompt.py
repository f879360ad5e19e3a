"""Text prompt -> material assignment per scene part.

The prompt is split into clauses (at , ; . and the words and / with / but). In each clause
we find material words (library names, tags, categories), colour / brightness / size
words, style words, and targets: part names (singular or plural, with synonyms such as
couch = sofa) or generic words for part categories ("floor", "walls", "furniture").
A clause's targets are its head nouns (in "floor lamp" the floor only modifies the lamp). A
clause with targets applies to them (part-name matches override category matches, later
clauses override earlier ones); a clause about a kind of part the scene lacks ("grey sofa"
among parts named Box001...) is left out (:func:`unplaced` lists them); a clause without
targets is a general hint applied where the material is typical for the part category. A
part's own name is read as such a clause about it ("Table_Steel", from a file's material
name), above the general hints and below the clauses that name the part or its category.
Parts left without a material get a seeded, coherent style: one draw per part category (so
all furniture shares one wood), biased by style words ("rustic", "modern", ...), and a
seeded accent palette for soft furnishings.
"""

from __future__ import annotations

import re
import zlib
from dataclasses import dataclass, field

import numpy as np

from . import vocab
from .library import LIBRARY, TINT_RANGE, material_stats, tint_to

RGB = tuple[float, float, float]


@dataclass(frozen=True)
class Assignment:
    """A part's material: a library name, a linear-RGB basecolor multiplier and a pattern
    scale multiplier (both passed on to `Material.evaluate`)."""

    material: str
    tint: RGB = (1.0, 1.0, 1.0)
    scale: float = 1.0


def _words(text: str) -> list[str]:
    """Lower-case words, singular; digits stay part of a word, so "Box002" names one object."""
    return [vocab.singular(w) for w in re.findall(r"[a-z0-9]+", text.lower())]


# Words describing each material: name tokens, tags and category, all singular.
_MATERIAL_WORDS: dict[str, frozenset[str]] = {
    name: frozenset(vocab.singular(w) for w in (*name.split("_"), *m.tags, m.category))
    for name, m in LIBRARY.items()
}
_DESCRIPTIVE = vocab.WEAK_WORDS | set(vocab.COLORS) | set(vocab.BRIGHTNESS)
# "terracotta" is both a colour and a material; it may select a material.
_STRONG = frozenset(w for ws in _MATERIAL_WORDS.values() for w in ws) - _DESCRIPTIVE | {"terracotta"}


@dataclass
class _Clause:
    index: int
    words: list[str]
    strong: set[str] = field(default_factory=set)
    colors: list[str] = field(default_factory=list)
    brightness: list[str] = field(default_factory=list)
    scale: float | None = None
    styles: list[str] = field(default_factory=list)

    @property
    def empty(self) -> bool:
        return not (self.strong or self.colors)


def _clause(index: int, words: list[str], strong: frozenset[str] = _STRONG) -> _Clause:
    """A clause's describing words sorted out: material (``strong``), colour, brightness, scale, style."""
    c = _Clause(index, words)
    for w in words:
        if w in strong:
            c.strong.add(w)
        if w in vocab.COLORS:
            c.colors.append(w)
        if w in vocab.BRIGHTNESS:
            c.brightness.append(w)
        if w in vocab.SCALES:
            c.scale = vocab.SCALES[w]
        if w in vocab.STYLES:
            c.styles.append(w)
    return c


def _parse(prompt: str) -> list[_Clause]:
    """Split into clauses; a fragment holding only colours ("black and white ...") joins the next."""
    fragments = re.split(r"[,;.\n]|\band\b|\bwith\b|\bbut\b|\bplus\b", prompt.lower())
    clauses: list[_Clause] = []
    carry: list[str] = []
    for frag in fragments:
        words = carry + _words(frag)
        carry = []
        if words and all(w in vocab.COLORS for w in words):
            carry = words
            continue
        clauses.append(_clause(len(clauses), words))
    if carry:
        clauses.append(_Clause(len(clauses), carry, colors=carry))
    return clauses


# Words that name parts: in a part's own name they say what it is, not what it is made of.
_NOUNS = frozenset(vocab.PART_NOUNS) | frozenset(vocab.TARGET_CATEGORIES) | frozenset().union(*vocab.NAME_SYNONYMS)
# Material words of a part's name: the library's material names ("Floor_Parquet"), and the other
# material words that name no part nor a modelling tool's primitive ("Box_001").
_NAME_STRONG = (_STRONG - _NOUNS - {"box", "block", "board", "sheet", "throw"}) | (
    _STRONG & {vocab.singular(w) for name in LIBRARY for w in name.split("_")})


def _name_clause(name: str) -> _Clause:
    """What a part's own name says it is made of, as a clause: the material, colour and
    brightness words a file's object or material name holds ("Table_Steel", "Box001_Wall_White")."""
    return _clause(-1, [w for w in _words(name) if w not in _NOUNS or w in _NAME_STRONG], _NAME_STRONG)


def _resolve(clause: _Clause, part_category: str | None) -> str | None:
    """Best library material for a clause's words, with tie-breaks by how typical each
    candidate is for the part category; None when no material word is present."""
    best, best_score = None, 0.0
    suited = vocab.SUITED.get(part_category, ()) if part_category else ()
    descriptive = set(clause.colors) | set(clause.brightness) | (set(clause.words) & vocab.WEAK_WORDS)
    for name, words in _MATERIAL_WORDS.items():
        hits = len(clause.strong & words)
        if not hits:
            continue
        score = 2.0 * hits + 0.5 * len(descriptive & words)
        if name in suited:
            score += 0.1 + 0.2 * (1.0 - suited.index(name) / len(suited))
        if score > best_score:
            best, best_score = name, score
    return best


def _categories_of(materials: tuple[str, ...]) -> set[str]:
    return {LIBRARY[m].category for m in materials}


# Words of a clause that describe nothing.
_FILLER = frozenset("a an the of in on at for to my our some very".split())
# A modelling tool's primitive names: "Box002" and "pCube3" are one object each, not a kind of part.
_PRIMITIVES = frozenset("box cube pcube cylinder pcylinder sphere psphere plane pplane cone torus mesh object "
                        "polysurface group geo node shape".split())


def _part_tokens(name: str) -> set[str]:
    """The words of a part name that a prompt may name it by (bare numbers and filler words such as the "a" of
    "wall_front_a", not): each word, a numbered word's stem unless a primitive's ("leg2": "leg"; "Box002" alone),
    and the part noun heading it when split at case changes and digits ("Sofa0": "sofa"; "FloorLamp": "lamp",
    not "floor")."""
    heads = (vocab.part_nouns(chunk) for chunk in re.split(r"[\W_]+", name))
    words = {w for w in _words(name) if not w.isdigit()}
    stems = {m.group(1) for w in words if (m := re.fullmatch(r"([a-z]{2,})[0-9]+", w))} - _PRIMITIVES
    return (words | stems | {nouns[-1] for nouns in heads if nouns}) - _FILLER


def _scene_tokens(parts: list[tuple[str, str]]) -> set[str]:
    """Every word by which a prompt may name one of ``parts``."""
    return set().union(*(_part_tokens(n) for n, _ in parts)) if parts else set()


def _heads(clause: _Clause, parts: list[tuple[str, str]]) -> list[str]:
    """The clause's target nouns (part-name words, part nouns, generic category words), less the
    nouns that modify the next one, as in English compounds: a "floor lamp" is a lamp, a "bed
    cover" a cover, so neither clause is about the floor or the bed. A colour or shade word in a
    part's name ("Counter_Wood_Dark", "Lamp_Fabric_White") names no part: "dark walnut floor" is
    about the floor."""
    tokens = _scene_tokens(parts) - _DESCRIPTIVE

    def noun(w: str) -> bool:
        return w in tokens or w in _NOUNS

    w = clause.words
    return [x for i, x in enumerate(w) if noun(x) and not (i + 1 < len(w) and noun(w[i + 1]))]


def _targets(clause: _Clause, parts: list[tuple[str, str]]) -> tuple[list[int], list[int]]:
    """Indices of parts named by the clause's head nouns (those whose names hold its other words too, when
    some do), and of parts whose category they name."""
    heads = _heads(clause, parts)
    wanted = set(heads)
    for group in vocab.NAME_SYNONYMS:
        if wanted & group:
            wanted |= group
    by_name = [i for i, (n, _) in enumerate(parts) if _part_tokens(n) & wanted]
    # The clause's other words (not its material or colour words) narrow it to the parts whose names hold them
    # too: "a coffee table" is about Coffee_Table, not Dining_Table (every table when no table's name says more),
    # and "white cabinets" still reaches Cabinet_Door beside Cabinet_White.
    others = set(clause.words) - wanted - _FILLER - _DESCRIPTIVE - _STRONG
    by_name = [i for i in by_name if _part_tokens(parts[i][0]) & others] or by_name
    cats = {c for w in heads for c in vocab.TARGET_CATEGORIES.get(w, ())}
    by_cat = [i for i, (_, c) in enumerate(parts) if c in cats and i not in by_name]
    return by_name, by_cat


def _absent(clause: _Clause, parts: list[tuple[str, str]]) -> bool:
    """Whether the clause is about a kind of part the scene does not have ("a grey sofa" in a
    scene whose parts are Box001...): it names a part noun and no part or category matches."""
    # A head that is a part's own name word would have matched it, so an unmatched head is a part
    # noun; "light" is also a colour word ("light oak") and names nothing alone.
    return any(w not in _DESCRIPTIVE for w in _heads(clause, parts)) and _targets(clause, parts) == ([], [])


def unplaced(prompt: str, parts: list[tuple[str, str]]) -> list[str]:
    """The clauses of ``prompt`` that :func:`assign` leaves out because they are about a kind of
    part the scene lacks (their words, space-separated), for a note to the user."""
    return [" ".join(c.words) for c in _parse(prompt or "") if not c.empty and _absent(c, parts)]


def unmatched(prompt: str, parts: list[tuple[str, str]]) -> list[str]:
    """The clauses of ``prompt`` about parts of the scene whose describing words name no library
    material, colour or tag ("glass coffee table": the library has no glass), for a note to the
    user: :func:`assign` gives those parts what their names say or the default style (their words,
    space-separated)."""
    known = _scene_tokens(parts) | _FILLER | _NOUNS | set(vocab.STYLES) | set(vocab.SCALES)
    return [" ".join(c.words) for c in _parse(prompt or "")
            if c.empty and _targets(c, parts) != ([], []) and any(w not in known for w in c.words)]


def prompt_notes(prompt: str, parts: list[tuple[str, str]]) -> list[str]:
    """One line per kind of clause :func:`assign` could not use (:func:`unplaced`,
    :func:`unmatched`), saying what happened to it and what to write instead; [] when none."""
    notes = []
    if left_out := unplaced(prompt, parts):
        names = [name for name, _ in parts]
        listed = ", ".join(names[:12]) + (", ..." if len(names) > 12 else "")
        notes.append(f"prompt: no part of this scene is named for {'; '.join(repr(c) for c in left_out)}, so "
                     f"{'it was' if len(left_out) == 1 else 'they were'} left out (parts: {listed}); name a part "
                     f"in the prompt to place one, e.g. '{names[0].split('_')[0]} dark oak'")
    if unknown := unmatched(prompt, parts):
        notes.append(f"prompt: the library has no material, colour or tag for {'; '.join(repr(c) for c in unknown)}, "
                     f"so {'its parts keep' if len(unknown) == 1 else 'their parts keep'} what their names say or the "
                     "default style (the library's materials are listed in mi_pipeline/materials/library.py)")
    return notes


def _tint(material: str, color: str | None, brightness: list[str]) -> RGB:
    """Linear multiplier taking the material's mean basecolor to the named colour, times
    brightness words; identity where the material already is that colour."""
    words = _MATERIAL_WORDS[material]
    tint = np.ones(3)
    if color is not None and color not in words:
        tint = tint_to(LIBRARY[material], np.asarray(vocab.COLORS[color]))
    for b in brightness:
        if b not in words:
            tint = tint * vocab.BRIGHTNESS[b]
    return tuple(float(v) for v in np.clip(tint, *TINT_RANGE))


def _closest(materials: tuple[str, ...], color: str, preferred: str) -> str:
    """The material whose mean basecolor needs the least tint to become ``color`` (``preferred`` on ties).

    Tinting a coloured material far from its own colour (blue paint x5 towards white) leaves
    a cast that clipping cannot remove; a material already near the colour keeps its texture.
    """
    target = np.log(np.maximum(np.asarray(vocab.COLORS[color]), 1e-3))

    def cost(m: str) -> float:
        mean, _ = material_stats(LIBRARY[m])
        shift = target - np.log(np.maximum(mean, 1e-3))
        # Chroma change (shift minus its mean) weighs more than a plain brightness change.
        return float(np.abs(shift - shift.mean()).max() * 2.0 + abs(shift.mean()))

    return min(materials, key=lambda m: (round(cost(m), 3), m != preferred))


def _default_style(seed: int, styles: list[str]) -> tuple[dict[str, str], tuple[str, ...]]:
    """Seeded per-category material picks and an accent palette (one draw per category, in
    a fixed order, so a part's pick never depends on which other parts exist)."""
    rng = np.random.default_rng(seed)
    palette = vocab.PALETTES[int(rng.integers(len(vocab.PALETTES)))]
    liked = frozenset().union(*(vocab.STYLES[s] for s in styles)) if styles else frozenset()
    picks = {}
    for cat in vocab.PART_CATEGORIES:
        # Liked typical picks first, then liked among the most suited, else the defaults.
        options = ([m for m in vocab.DEFAULTS[cat] if m in liked]
                   or [m for m in vocab.SUITED[cat][:8] if m in liked] or list(vocab.DEFAULTS[cat]))
        picks[cat] = options[int(rng.integers(len(options)))]
    return picks, palette


def assign(prompt: str, parts: list[tuple[str, str]], seed: int = 0) -> dict[str, Assignment]:
    """Assign a library material, tint and scale to every part from a text prompt.

    parts: (part_name, part_category) pairs, categories from PART_CATEGORIES. Returns
    {part_name: Assignment}; deterministic for a given prompt, parts and seed.
    """
    vocab.check_parts(parts)
    # What each part's own name says it is made of, read once: a clause and its material.
    named = [_name_clause(name) for name, _ in parts]
    own = [None if c.empty else _resolve(c, cat) for c, (_, cat) in zip(named, parts)]
    clauses = _parse(prompt or "")
    # Updates: (priority, clause index, part index, material or None, clause).
    updates: list[tuple[int, int, int, str | None, _Clause]] = []
    for c in clauses:
        if c.empty:
            continue
        by_name, by_cat = _targets(c, parts)
        if by_name or by_cat:
            material = _resolve(c, None)
            if material is not None and len(by_name) > 1:
                # A name shared by several parts (bed frame, bed cover): keep those the
                # material suits, if any.
                cat = LIBRARY[material].category
                fit = [i for i in by_name if cat in _categories_of(vocab.SUITED[parts[i][1]])]
                by_name = fit or by_name
                # One object's parts named for their materials ("Chair_Leather", "Chair_Metal"): a
                # clause naming one of those materials is about its parts, not the others.
                if any(own[i] is not None and LIBRARY[own[i]].category == cat for i in by_name):
                    by_name = [i for i in by_name if own[i] is None or LIBRARY[own[i]].category == cat]
            for prio, idx in ((4, by_name), (3, by_cat)):
                for i in idx:
                    m = _resolve(c, parts[i][1]) if material is not None else None
                    updates.append((prio, c.index, i, m, c))
            continue
        if _absent(c, parts):
            # About a part the scene lacks: applying it everywhere would turn every object into it.
            continue
        # A general hint: only where the material is typical for the part category.
        for i, (_, cat) in enumerate(parts):
            m = _resolve(c, cat)
            if m is not None and LIBRARY[m].category in _categories_of(vocab.DEFAULTS[cat]):
                updates.append((1, c.index, i, m, c))
            elif m is None and not c.strong and cat in ("wall", "soft", "object"):
                updates.append((1, c.index, i, None, c))

    # A part's own name ("Table_Steel"): above the prompt's general hints, below its clauses about the part.
    for i, c in enumerate(named):
        if not c.empty:
            updates.append((2, c.index, i, own[i], c))

    state: list[dict] = [{"material": None, "color": None, "brightness": [], "color_prio": 0, "color_of": None,
                          "scale": 1.0} for _ in parts]
    for prio, _, i, m, c in sorted(updates, key=lambda u: (u[0], u[1])):
        s = state[i]
        if m is not None:
            s["material"] = m
            said_with = s["color_of"] is not None and LIBRARY[s["color_of"]].category != LIBRARY[m].category
            if not (c.colors or c.brightness) and (s["color_prio"] < prio or said_with):
                # A material a weightier clause names comes in its own colour, not in a vaguer
                # clause's: "white" as a general hint leaves a "brass floor lamp" brass. Nor does a
                # colour said of another kind of material reach it: "a black leather chair with a
                # chrome base" leaves the base chrome ("black chair, leather chair": black leather).
                s["color"], s["brightness"], s["color_of"] = None, [], None
        if c.colors or c.brightness:
            # A later colour replaces an earlier shade too: "dark walnut counter, white marble top".
            s["color"] = c.colors[0] if c.colors else s["color"]
            s["brightness"] = c.brightness
            s["color_prio"], s["color_of"] = prio, m
        if c.scale is not None:
            s["scale"] = c.scale

    styles = [w for c in clauses for w in c.styles]
    picks, palette = _default_style(seed, styles)
    soft_rank = 0
    out: dict[str, Assignment] = {}
    for (name, cat), s in zip(parts, state):
        material, color = s["material"], s["color"]
        if material is None:
            # The name's head noun, as the loaders read its category: "monitor_stand" is a monitor's.
            noun = (vocab.part_nouns(name) or [None])[-1]
            if cat == "object" or noun in vocab.NOUN_DEFAULTS:
                # Objects vary per part, seeded by the part's name, among their noun's or category's defaults;
                # numbered siblings ("leg1" to "leg4", "Stool_Seat_2") are one kind of object and share the draw.
                options = vocab.NOUN_DEFAULTS.get(noun, vocab.DEFAULTS[cat])
                rng = np.random.default_rng([seed, zlib.crc32(re.sub(r"\d+", "", name).encode())])
                material = options[int(rng.integers(len(options)))]
                material = material if color is None else _closest(options, color, material)
            else:
                material = picks[cat] if color is None else _closest(vocab.DEFAULTS[cat], color, picks[cat])
            if cat == "soft" and color is None:
                color = palette[soft_rank % len(palette)]
                soft_rank += 1
        out[name] = Assignment(material, _tint(material, color, s["brightness"]), s["scale"])
    return out
