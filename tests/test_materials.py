"""Tests of mi_pipeline.materials: noise, the material library, prompt and image matching."""

from __future__ import annotations

import numpy as np
import pytest

from mi_pipeline.materials import (
    CATEGORIES, LIBRARY, PART_CATEGORIES, Assignment, Material, assign, assign_from_image,
    constant_material, fbm, get, gradient_noise, material_stats, prompt_notes, turbulence, unmatched, unplaced,
    value_noise, worley,
)

LISTED = ("wood", "stone", "tile", "fabric", "carpet", "concrete", "plaster", "metal", "plastic",
          "ceramic", "leather", "paper")
LUM = np.array([0.2126, 0.7152, 0.0722], dtype=np.float32)


def _probe(n: int = 6000, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points spread over a 1 m cube with random axis-aligned and oblique unit normals."""
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0.0, 1.0, (n, 3)).astype(np.float32)
    nrm = rng.normal(size=(n, 3)).astype(np.float32)
    nrm[: n // 2] = np.eye(3, dtype=np.float32)[rng.integers(0, 3, n // 2)]
    return pts, nrm / np.linalg.norm(nrm, axis=1, keepdims=True)


@pytest.fixture(scope="module")
def probe() -> tuple[np.ndarray, np.ndarray]:
    return _probe()


@pytest.fixture(scope="module")
def evaluated(probe) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    return {name: m.evaluate(*probe, seed=0) for name, m in LIBRARY.items()}


class TestNoise:
    pts = np.random.default_rng(1).uniform(-20, 20, (20000, 3)).astype(np.float32)

    @pytest.mark.parametrize("fn", [value_noise, gradient_noise, fbm, turbulence])
    def test_shape_range_determinism(self, fn):
        a = fn(self.pts, seed=3)
        assert a.shape == (len(self.pts),) and a.dtype == np.float32
        assert np.all(np.isfinite(a)) and np.all(np.abs(a) <= 1.0 + 1e-5)
        assert a.std() > 0.05
        np.testing.assert_array_equal(a, fn(self.pts, seed=3))
        assert np.mean(np.abs(a - fn(self.pts, seed=4))) > 0.02

    def test_gradient_noise_zero_on_lattice(self):
        lattice = np.random.default_rng(0).integers(-50, 50, (500, 3)).astype(np.float32)
        np.testing.assert_allclose(gradient_noise(lattice, seed=7), 0.0, atol=1e-6)

    def test_noise_is_continuous(self):
        eps = np.float32(1e-3)
        d = np.abs(fbm(self.pts + eps, seed=1) - fbm(self.pts, seed=1))
        assert d.max() < 0.05

    def test_turbulence_nonnegative(self):
        assert turbulence(self.pts).min() >= 0.0

    def test_worley(self):
        f1, f2, ids = worley(self.pts, seed=2)
        assert f1.shape == f2.shape == ids.shape == (len(self.pts),)
        assert np.all(f1 <= f2 + 1e-6) and np.all(f1 >= 0.0)
        # With one feature per unit cell, nothing is farther than the cell diagonal.
        assert f1.max() < np.sqrt(3.0) + 1e-5
        # Cell ids are per-cell hashes: many distinct cells over a 40 m cube.
        assert len(np.unique(ids)) > 1000

    def test_empty_point_sets(self):
        empty = np.zeros((0, 3), np.float32)
        for fn in (value_noise, gradient_noise, fbm, turbulence):
            assert fn(empty).shape == (0,) and fn(empty).dtype == np.float32
        assert [a.shape for a in worley(empty)] == [(0,)] * 3

    def test_gradient_noise_matches_numpy(self):
        """The Dr.Jit kernel gives the bits of the same float32 / uint32 arithmetic in NumPy, written out here:
        lowbias32-mixed corner hashes, Perlin's gradients, quintic fade, trilinear blend (negative cells too)."""
        def mix(h):
            for shift, mul in ((16, 0x7FEB352D), (15, 0x846CA68B)):
                h = (h ^ (h >> np.uint32(shift))) * np.uint32(mul)
            return h ^ (h >> np.uint32(16))

        grad = np.array([[1, 1, 0], [-1, 1, 0], [1, -1, 0], [-1, -1, 0], [1, 0, 1], [-1, 0, 1], [1, 0, -1], [-1, 0, -1],
                         [0, 1, 1], [0, -1, 1], [0, 1, -1], [0, -1, -1], [1, 1, 0], [-1, 1, 0], [0, -1, 1], [0, -1, -1]],
                        np.float32)
        pts = np.random.default_rng(3).uniform(-40.0, 40.0, (4000, 3)).astype(np.float32)
        seed = 11
        fl = np.floor(pts)
        cell, f = fl.astype(np.int32), pts - fl
        s = np.uint32((seed * 0x9E3779B1 + 0x632BE5AB) & 0xFFFFFFFF)
        mults = np.array([0x8DA6B343, 0xD8163841, 0xCB1AB31F], np.uint32)
        dots = []
        with np.errstate(over="ignore"):
            for i in range(8):
                d = (i & 1, (i >> 1) & 1, i >> 2)
                h = (cell + np.int32(d)).astype(np.uint32) * mults
                g = grad[mix(h[:, 0] ^ h[:, 1] ^ (h[:, 2] ^ s)) & np.uint32(15)]
                o = [f[:, k] - float(d[k]) for k in range(3)]
                dots.append(g[:, 0] * o[0] + g[:, 1] * o[1] + g[:, 2] * o[2])
        u, v, w = (t * t * t * (t * (t * 6.0 - 15.0) + 10.0) for t in f.T)
        x = [dots[k] + u * (dots[k + 1] - dots[k]) for k in (0, 2, 4, 6)]
        y0, y1 = x[0] + v * (x[1] - x[0]), x[2] + v * (x[3] - x[2])
        np.testing.assert_array_equal(gradient_noise(pts, seed), (y0 + w * (y1 - y0)).astype(np.float32))


class TestLibrary:
    def test_size_names_categories(self):
        assert len(LIBRARY) >= 30
        assert all(name == m.name for name, m in LIBRARY.items())
        cats = {m.category for m in LIBRARY.values()}
        assert set(LISTED) <= cats <= set(CATEGORIES)
        for m in LIBRARY.values():
            assert m.tags and m.scale > 0 and 0 <= m.roughness[0] <= m.roughness[1] <= 1

    def test_outputs_valid(self, probe, evaluated):
        n = len(probe[0])
        for name, (base, rough, metal) in evaluated.items():
            m = LIBRARY[name]
            assert base.shape == (n, 3) and rough.shape == (n,) and metal.shape == (n,), name
            assert base.dtype == rough.dtype == metal.dtype == np.float32, name
            for a in (base, rough, metal):
                assert np.all(np.isfinite(a)) and a.min() >= 0.0 and a.max() <= 1.0, name
            lo, hi = m.roughness
            assert rough.min() >= lo - 1e-6 and rough.max() <= hi + 1e-6, name

    def test_physical_plausibility(self, evaluated):
        for name, (base, rough, metal) in evaluated.items():
            m = LIBRARY[name]
            if m.category == "metal":
                assert np.all(metal == 1.0), name
                assert base.mean(0).max() > 0.15, name
            else:
                assert np.all(metal == 0.0), name
                assert base.min() >= 0.02 - 1e-6 and base.max() <= 0.9 + 1e-6, name
        assert get("chrome").roughness[1] <= 0.2 and get("steel_polished").roughness[1] <= 0.2
        assert 0.3 <= get("steel_brushed").roughness[0] <= get("steel_brushed").roughness[1] <= 0.45
        assert get("ceramic_glazed").roughness == (0.1, 0.2)
        assert all(LIBRARY[n].roughness[0] >= 0.8 for n in ("linen", "velvet", "cotton", "carpet"))
        gold = material_stats(get("gold"))[0]
        assert gold[0] > gold[1] > gold[2] and gold[0] > 0.85

    def test_spatial_variation(self, evaluated):
        for name, (base, rough, _) in evaluated.items():
            lum = base @ LUM
            assert lum.std() > 2e-3 or rough.std() > 1e-2, name
            assert lum.std() > 1e-3, name

    def test_patterned_materials_vary_at_tile_scale(self):
        # A floor line through 1 m must cross grout / seams: a few distinct dark minima.
        x = np.linspace(0.0, 1.0, 2000, dtype=np.float32)
        pts = np.stack([x, np.zeros_like(x), np.full_like(x, 0.013)], 1)
        nrm = np.tile(np.float32([0, 1, 0]), (len(x), 1))
        for name in ("tile_white", "tile_checker", "wood_planks", "brick_red"):
            lum = get(name).evaluate(pts, nrm)[0] @ LUM
            assert lum.max() - lum.min() > 0.05, name

    def test_determinism_and_seed(self, probe):
        for name in ("oak", "marble_white", "granite", "tile_mosaic", "linen", "steel_brushed"):
            m = get(name)
            a = m.evaluate(*probe, seed=5)
            b = m.evaluate(*probe, seed=5)
            c = m.evaluate(*probe, seed=6)
            for x, y in zip(a, b):
                np.testing.assert_array_equal(x, y)
            assert np.abs(a[0] - c[0]).mean() > 1e-4 or np.abs(a[1] - c[1]).mean() > 1e-4, name

    def test_tint_and_scale(self, probe):
        m = get("plaster_white")
        base = m.evaluate(*probe)[0]
        red = m.evaluate(*probe, tint=np.array([1.0, 0.1, 0.1]))[0]
        assert red[:, 0].mean() > 3 * red[:, 1].mean() and base[:, 0].mean() < 1.2 * base[:, 1].mean()
        big = get("tile_white").evaluate(*probe, scale=2.0)[0]
        assert not np.array_equal(big, get("tile_white").evaluate(*probe)[0])

    def test_constant_material(self, probe):
        m = constant_material("grey", (0.2, 0.4, 0.6), 0.35, 0.0)
        assert isinstance(m, Material) and m.is_constant
        base, rough, metal = m.evaluate(*probe, seed=9)
        np.testing.assert_array_equal(base, np.broadcast_to(np.float32([0.2, 0.4, 0.6]), base.shape))
        np.testing.assert_array_equal(rough, np.float32(0.35))
        np.testing.assert_array_equal(metal, np.float32(0.0))
        assert Material.constant("m", (1, 1, 1), 0.1, 1.0).category == "metal"

    def test_get(self):
        assert get("Marble White") is LIBRARY["marble_white"]
        with pytest.raises(ValueError, match="marble"):
            get("marbel_white")


PARTS = [("floor", "floor"), ("wall_north", "wall"), ("wall_east", "wall"), ("ceiling", "ceiling"),
         ("bed", "furniture"), ("table", "furniture"), ("wardrobe", "furniture"),
         ("bed_cover", "soft"), ("curtains", "soft"), ("vase", "object"), ("lamp", "object"),
         ("door_handle", "metal_fixture"), ("fridge", "appliance"), ("basin", "sanitary")]


class TestPrompt:
    def test_example_prompt(self):
        out = assign("white marble floor, walnut furniture, golden vase", PARTS, seed=0)
        assert set(out) == {n for n, _ in PARTS}
        assert out["floor"].material == "marble_white"
        assert out["bed"].material == out["table"].material == out["wardrobe"].material == "walnut"
        assert out["vase"].material == "gold"
        assert all(isinstance(a, Assignment) for a in out.values())

    @pytest.mark.parametrize("color", ["white", "grey", "beige", "red"])
    def test_colour_alone_comes_out_that_colour(self, color):
        """A colour with no material word: the tinted mean basecolor has the colour's hue (no cast)."""
        from mi_pipeline.materials.vocab import COLORS

        target = np.asarray(COLORS[color])
        for seed in range(6):
            a = assign(f"{color} walls", PARTS, seed=seed)["wall_north"]
            got = material_stats(LIBRARY[a.material])[0] * np.asarray(a.tint)
            ratio = np.log(np.maximum(got, 1e-3)) - np.log(np.maximum(target, 1e-3))
            # Channel ratios to the named colour agree within 15%: brightness may differ, hue not.
            assert np.ptp(ratio) < np.log(1.15), (color, seed, a, got)

    def test_deterministic(self):
        for p in ("white marble floor, walnut furniture, golden vase", "", "rustic cabin"):
            assert assign(p, PARTS, seed=3) == assign(p, PARTS, seed=3)
        styles = {tuple(a.material for a in assign("", PARTS, seed=s).values()) for s in range(8)}
        assert len(styles) > 1

    def test_clauses_colors_and_plurals(self):
        out = assign("a cozy bedroom with oak floor and blue linen bed cover, red walls", PARTS)
        assert LIBRARY[out["floor"].material].category == "wood"
        assert out["bed_cover"].material == "linen"
        tint = np.array(out["bed_cover"].tint)
        assert tint[2] > 2 * tint[0]
        for wall in ("wall_north", "wall_east"):
            m = LIBRARY[out[wall].material]
            base, _ = material_stats(m)
            c = base * np.array(out[wall].tint)
            assert c[0] > 2 * c[1] and c[0] > 2 * c[2]

    def test_synonyms_and_categories(self):
        out = assign("brushed steel fixtures; timber flooring; tiles on the walls", PARTS)
        assert out["door_handle"].material == "steel_brushed"
        assert LIBRARY[out["floor"].material].category == "wood"
        assert LIBRARY[out["wall_north"].material].category == "tile"
        out = assign("large checkerboard floor, black marble tables", PARTS)
        assert out["floor"].material == "tile_checker" and out["floor"].scale == 2.0
        assert out["table"].material == "marble_black"
        # A Revit export names its fridge for what it is: the fridge clause finds it, and it is an appliance.
        from mi_pipeline.scene.mesh import category_for

        fridge = "Specialty_Equipment_M_Refrigerator__322330_"
        assert category_for(fridge) == "appliance"
        out = assign("stainless steel fridge, white quartz worktop",
                     [(fridge, "appliance"), ("Counter_Top", "furniture"), ("Cabinet", "furniture")])
        assert out[fridge].material == "steel_brushed" and out["Counter_Top"].material == "granite"
        # A file's "Shelf" is the prompt's bookshelf, and the name beats the furniture clause.
        out = assign("a walnut bookshelf, oak furniture", [("Shelf", "furniture"), ("Cabinet", "furniture")])
        assert out["Shelf"].material == "walnut" and out["Cabinet"].material == "oak"
        # A clause's modifier narrows it to the parts whose names hold it: the coffee table is travertine, the
        # dining table and its legs walnut, whichever clause comes last; a plain "table" clause still reaches both.
        parts = [("Dining_Table", "furniture"), ("Dining_Table_Leg_0", "furniture"), ("Coffee_Table", "furniture")]
        for prompt in ("a walnut dining table, a travertine coffee table", "a travertine coffee table, a walnut dining table"):
            out = assign(prompt, parts)
            assert [out[n].material for n, _ in parts] == ["walnut", "walnut", "travertine"], prompt
        assert {a.material for a in assign("oak tables", parts).values()} == {"oak"}
        # Material and colour words do not narrow: both cabinets are lacquered white.
        out = assign("white lacquered cabinets", [("Cabinet_White", "furniture"), ("Cabinet_Door", "furniture")])
        assert out["Cabinet_White"].material == out["Cabinet_Door"].material == "plastic_white"
        # SketchUp's carpet component is the prompt's rug (and a carpet clause still reaches a rug).
        parts = [("SketchUp_Carpet_Pink", "soft"), ("Rug", "soft"), ("Bed_Fabric_Blue", "soft")]
        out = assign("a dark green velvet rug", parts)
        assert out["SketchUp_Carpet_Pink"].material == out["Rug"].material == "velvet"
        assert out["Bed_Fabric_Blue"].material != "velvet"
        assert assign("a denim carpet", parts)["Rug"].material == "denim"

    def test_name_beats_category(self):
        out = assign("oak furniture, white lacquered wardrobe", PARTS)
        assert out["table"].material == "oak"
        assert out["wardrobe"].material == "plastic_white"

    def test_general_hint_where_compatible(self):
        out = assign("brass", PARTS, seed=1)
        assert out["door_handle"].material == "brass"
        assert LIBRARY[out["floor"].material].category != "metal"
        assert LIBRARY[out["wall_north"].material].category != "metal"

    def test_unmatched_parts_plausible_and_coherent(self):
        from mi_pipeline.materials.vocab import SUITED
        for seed in range(6):
            out = assign("", PARTS, seed=seed)
            for name, cat in PARTS:
                assert out[name].material in SUITED[cat], (seed, name)
            assert out["bed"].material == out["table"].material == out["wardrobe"].material
            assert out["wall_north"] == out["wall_east"]

    def test_compound_nouns_target_their_head(self):
        out = assign("black steel floor lamp", PARTS, seed=0)
        assert LIBRARY[out["lamp"].material].category == "metal"
        assert out["floor"] == assign("", PARTS, seed=0)["floor"]
        out = assign("blue linen bed cover", PARTS, seed=0)
        assert out["bed_cover"].material == "linen" and out["bed"].material != "linen"

    def test_parts_numbered_as_roomplan_names_them(self):
        """Apple RoomPlan names objects by category and index ("Sofa0", "Chair1"); the noun heads the name, so
        "sofa" names Sofa0, while a "FloorLamp1" is still no floor and "Box002" stays one object."""
        parts = [("Floor0", "floor"), ("Wall0", "wall"), ("Sofa0", "soft"), ("Chair0", "furniture"), ("Chair1", "furniture"),
                 ("Table0", "furniture"), ("FloorLamp1", "object"), ("Box002", "object")]
        prompt = "a mustard velvet sofa, black steel chairs, a walnut table, a grey concrete floor, a cardboard box"
        out, plain = assign(prompt, parts, seed=0), assign("", parts, seed=0)
        assert out["Sofa0"].material == "velvet" and out["Table0"].material == "walnut"
        assert LIBRARY[out["Chair0"].material].category == LIBRARY[out["Chair1"].material].category == "metal"
        assert out["Floor0"].material.startswith("concrete") and out["FloorLamp1"] == plain["FloorLamp1"]
        assert out["Box002"] == plain["Box002"] and unplaced(prompt, parts) == []

    def test_clause_about_an_absent_part_is_left_out(self):
        """A modelling tool's names (Box001...) match no noun of the prompt: those clauses change
        nothing (before, the steel lamp became a general hint and every object turned steel)."""
        parts = [("Box001_floor", "floor"), ("Box001_walls", "wall"), ("Box002", "object"), ("Cylinder001", "object")]
        prompt = "light oak floor, grey wool sofa, black steel floor lamp, white painted walls"
        out, plain = assign(prompt, parts, seed=0), assign("", parts, seed=0)
        assert out["Box002"] == plain["Box002"] and out["Cylinder001"] == plain["Cylinder001"]
        assert out["Box001_floor"].material == "oak" and out["Box001_walls"] != plain["Box001_walls"]
        assert unplaced(prompt, parts) == ["grey wool sofa", "black steel floor lamp"]
        assert unplaced("black steel floor lamp, oak floor", PARTS) == [] and unplaced("brass", parts) == []
        # The user's note names both clauses, the scene's parts and a way to place one.
        (note,) = prompt_notes(prompt, parts)
        assert "'grey wool sofa'; 'black steel floor lamp'" in note and "Box001_floor" in note
        assert "e.g. 'Box001 dark oak'" in note and prompt_notes("oak floor", parts) == []

    def test_floorboards_parquet_and_a_planter(self):
        """Words for a floor's boards are about the floor ("limed oak floorboards", "dark parquet"; parquet was left
        out as a part the scene lacks), and a clause about a planter the scene lacks changes nothing (it was a
        general hint, and a terracotta planter tiled the floor)."""
        parts = [("Floor_slab_Floor", "floor"), ("Wall_north_Plaster", "wall"), ("Rug_Wool", "soft"), ("Plant", "object")]
        plain = assign("", parts, seed=0)
        prompt = "limed oak floorboards, a terracotta planter"
        out = assign(prompt, parts, seed=0)
        assert out["Floor_slab_Floor"].material == "wood_planks" and out["Plant"] == plain["Plant"]
        assert unplaced(prompt, parts) == ["a terracotta planter"]
        assert assign("dark parquet", parts, seed=0)["Floor_slab_Floor"].material == "parquet"
        assert unplaced("dark parquet", parts) == []
        potted = parts + [("Decor_Planter", "object")]
        assert assign(prompt, potted, seed=0)["Decor_Planter"].material == "tile_terracotta"

    def test_numbered_siblings_share_a_material_and_light_woods_are_oak(self):
        """A Maya workbench's four legs the prompt does not name ("workbench_leg1_geo" to 4) are one kind of object:
        one material for all four under every seed (each leg was drawn on its own: brass, blue and red plastic in
        one room); "birch plywood" (and maple, beech) is a light wood, oak, not a clause the library lacks."""
        legs = [(f"workbench_leg{k}_geo", "object") for k in range(1, 5)]
        parts = [("floor_geo", "floor"), ("workbench_top_geo", "furniture"), *legs]
        for seed in range(6):
            out = assign("", parts, seed=seed)
            assert len({out[n].material for n, _ in legs}) == 1, seed
        prompt = "a birch plywood workbench"
        out = assign(prompt, parts, seed=0)
        assert {out[n].material for n, _ in parts[1:]} == {"oak"} and unmatched(prompt, parts) == []
        assert assign("maple workbench", parts)["workbench_top_geo"].material == "oak"

    def test_clause_whose_material_the_library_lacks_is_named(self):
        """"glass table": the library has no glass, so the table keeps the default style and the
        clause is named for a note, as is "crystal chandelier" (the lamp); a known material, a
        colour, a bare part name or a clause about an absent part (unplaced's) are not."""
        prompt = "glass table, oak wardrobe, white curtains, the fridge, glass armchair, crystal chandelier"
        out = assign(prompt, PARTS, seed=0)
        assert out["table"] == assign("", PARTS, seed=0)["table"] and out["wardrobe"].material == "oak"
        assert unmatched(prompt, PARTS) == ["glass table", "crystal chandelier"]
        assert [n.split(", so")[0] for n in prompt_notes(prompt, PARTS)] == [
            "prompt: the library has no material, colour or tag for 'glass table'; 'crystal chandelier'"]

    def test_an_objects_parts_named_for_materials(self):
        """SketchUp-style parts of one chair and one lamp, named for their materials: a clause
        naming one of those materials is about its parts only; a vaguer clause's colour does not
        tint a material a weightier clause names; colour words in part names name no part."""
        parts = [("Chair_1_Leather_Black", "furniture"), ("Chair_1_Metal_Aluminum_Anodized", "furniture"),
                 ("Lamp_1_Metal_Brass", "object"), ("Lamp_1_Fabric_White", "object"),
                 ("Counter_Wood_Dark", "furniture"), ("Floor_Tiles", "floor")]
        prompt = "black leather office chair, brass floor lamp with a white shade, dark walnut floor"
        out, plain = assign(prompt, parts, seed=0), assign("", parts, seed=0)
        assert out["Chair_1_Leather_Black"].material == "leather_black"
        assert out["Chair_1_Metal_Aluminum_Anodized"].material == "aluminium"
        assert out["Lamp_1_Metal_Brass"] == Assignment("brass")
        assert out["Lamp_1_Fabric_White"] == plain["Lamp_1_Fabric_White"]
        assert out["Floor_Tiles"].material == "walnut" and out["Counter_Wood_Dark"] == plain["Counter_Wood_Dark"]
        assert unplaced(prompt, parts) == ["a white shade"]

    def test_a_colour_far_from_the_materials(self):
        """"green velvet": the library's velvet is red, with a green mean of about 0.015; its tint
        still brings the mean to the named green (it was capped at 5x, a grey)."""
        from mi_pipeline.materials.vocab import COLORS

        (a,) = assign("green velvet armchair", [("armchair", "soft")], seed=0).values()
        mean, _ = material_stats(LIBRARY[a.material])
        assert a.material == "velvet"
        np.testing.assert_allclose(mean * np.asarray(a.tint), COLORS["green"], rtol=0.02)

    def test_a_parts_own_name_says_what_it_is_made_of(self):
        """A file's material names ("Table_Steel", "Wall_White") choose the material where the
        prompt is silent about the part; its general hints do not override them, a clause naming
        the part or its category does; a primitive's name ("Box_001", "Cube.003") says nothing."""
        parts = [("Box006_Table_Steel", "furniture"), ("Box001_Floor_Parquet", "floor"), ("Wall_White", "wall"),
                 ("Lamp_Chrome", "object"), ("Box_001", "object")]
        out = assign("", parts, seed=0)
        assert out["Box006_Table_Steel"].material.startswith("steel") and out["Lamp_Chrome"].material == "chrome"
        assert out["Box001_Floor_Parquet"].material == "parquet"
        lum = material_stats(LIBRARY[out["Wall_White"].material])[0] * np.array(out["Wall_White"].tint)
        assert float(lum @ LUM) > 0.6
        assert out["Box_001"] == assign("", [("Box_001", "object")], seed=0)["Box_001"]
        assert assign("modern walnut", parts, seed=0)["Box006_Table_Steel"] == out["Box006_Table_Steel"]
        told = assign("oak table, marble floor", parts, seed=0)
        assert told["Box006_Table_Steel"].material == "oak" and told["Box001_Floor_Parquet"].material.startswith("marble")

    def test_a_blender_cafe_prompt(self):
        """Blender's names with glTF materials: "pendant lamps" are the Pendant parts (a pendant
        is a lamp), and a later clause's colour replaces an earlier one's shade ("dark walnut
        counter with a white marble top": the top is not darkened)."""
        parts = [("Pendant.000_Brass", "object"), ("Counter_1_Marble", "furniture"), ("Counter_2_Wood_Dark", "furniture")]
        prompt = "dark walnut counter with a white marble top, copper pendant lamps"
        out = assign(prompt, parts, seed=0)
        assert unplaced(prompt, parts) == [] and out["Pendant.000_Brass"].material == "copper"
        assert out["Counter_1_Marble"] == Assignment("marble_white") and out["Counter_2_Wood_Dark"].material == "walnut"

    def test_a_maya_office_prompt(self):
        """Maya's names (``<object>_geo_<shading group>``, numbered pieces, lettered walls): the "a" of a
        clause names no "wall_front_a", "legs" reach "desk_leg2", a colour said of the chair's leather
        does not reach its chrome base (a colour said alone reaches a later material), and books and a
        monitor get what books and screens are made of."""
        parts = [("wall_front_a_geo_lambertNSG", "wall"), ("wall_back_geo_lambertNSG", "wall"),
                 ("desk_top_geo_blinn1SG", "furniture"), ("desk_leg2_geo_blinn1SG", "furniture"),
                 ("chair_seat_geo_phong1SG", "furniture"), ("chair_base2_geo_phong2SG", "furniture"),
                 ("book_row1_geo_lambert5SG", "object"), ("book_row2_geo_lambert5SG", "object"),
                 ("monitor_geo_blinn2SG", "appliance")]
        prompt = "a dark walnut desk with steel legs, a black leather office chair with a chrome base, sage walls"
        out = assign(prompt, parts, seed=0)
        assert out["wall_front_a_geo_lambertNSG"] == out["wall_back_geo_lambertNSG"] == Assignment("paint_sage")
        assert out["desk_top_geo_blinn1SG"].material == "walnut" and out["desk_leg2_geo_blinn1SG"].material.startswith("steel")
        assert out["chair_seat_geo_phong1SG"] == Assignment("leather_black")
        assert out["chair_base2_geo_phong2SG"] == Assignment("chrome")
        black_leather = assign("a black office chair, leather chair", parts, seed=0)["chair_seat_geo_phong1SG"]
        mean, _ = material_stats(LIBRARY[black_leather.material])
        assert black_leather.material.startswith("leather") and float(LUM @ (mean * black_leather.tint)) < 0.03
        for seed in range(4):
            plain = assign("", parts, seed=seed)
            assert {LIBRARY[plain[p].material].category for p in ("book_row1_geo_lambert5SG", "book_row2_geo_lambert5SG")} <= {
                "paper", "leather", "plastic"}
            assert plain["monitor_geo_blinn2SG"].material == "plastic_black_matte"

    def test_unknown_words_and_category(self):
        out = assign("zorblax quux", PARTS, seed=0)
        assert out == assign("", PARTS, seed=0)
        with pytest.raises(ValueError, match="category"):
            assign("", [("thing", "spaceship")])


class TestImagePrompt:
    def test_mostly_red_image(self):
        rng = np.random.default_rng(0)
        img = np.empty((120, 160, 3), dtype=np.float32)
        img[:] = (0.75, 0.12, 0.10)
        img[90:] = (0.55, 0.15, 0.12)
        img[:8, :30] = (0.95, 0.95, 0.9)
        img += rng.normal(0, 0.02, img.shape).astype(np.float32)
        out = assign_from_image(np.clip(img, 0, 1), PARTS, seed=0)
        assert set(out) == {n for n, _ in PARTS}
        for name in ("wall_north", "floor"):
            base, _ = material_stats(LIBRARY[out[name].material])
            c = base * np.array(out[name].tint)
            assert c[0] > 1.8 * c[1] and c[0] > 1.8 * c[2], name
        assert out == assign_from_image(np.clip(img, 0, 1), PARTS, seed=0)

    def test_gloss_picks_smoother_materials(self):
        flat = np.full((64, 64, 3), 0.5, dtype=np.float32)
        glossy = flat.copy()
        glossy[::8, ::8] = 1.0
        glossy[1::8, ::8] = 1.0
        parts = [("floor", "floor")]
        r_flat = material_stats(LIBRARY[assign_from_image(flat, parts)["floor"].material])[1]
        r_gloss = material_stats(LIBRARY[assign_from_image(glossy, parts)["floor"].material])[1]
        assert r_gloss < r_flat

    def test_bad_image(self):
        with pytest.raises(ValueError):
            assign_from_image(np.zeros((4, 4)), PARTS)


def test_part_categories_listed():
    assert set(PART_CATEGORIES) == {"floor", "wall", "ceiling", "furniture", "soft", "metal_fixture",
                                    "object", "appliance", "sanitary"}
    # PARTS holds every category, so the prompt and image-prompt tests above reach each one's
    # tables (an image prompt needs a colour target per category).
    assert {c for _, c in PARTS} == set(PART_CATEGORIES)
    from mi_pipeline.materials.vocab import DEFAULTS, SUITED
    assert set(DEFAULTS) == set(SUITED) == set(PART_CATEGORIES)
