"""The reference corpus: determinism from (seed, index), stable ids, masks, terrains, corruption."""

from __future__ import annotations

import numpy as np

from pacerplus.body.skeleton import SKELETON
from pacerplus.policy.collect import load_train_config
from pacerplus.policy.corpus import build_mask, build_reference, build_terrain, corpus_items, sample_item

CFG = load_train_config(None)["collect"]["corpus"]


def test_same_seed_same_items_and_references() -> None:
    a, b = corpus_items(CFG, 3, 6), corpus_items(CFG, 3, 6)
    assert [x.to_dict() for x in a] == [x.to_dict() for x in b]
    assert [x.item_id for x in a] == [f"s3-{i:06d}" for i in range(6)]
    for x, y in zip(a[:3], b[:3]):
        ra, rb = build_reference(x), build_reference(y)
        np.testing.assert_array_equal(ra.clip.root_pos, rb.clip.root_pos)
        np.testing.assert_array_equal(ra.clip.local_quat, rb.clip.local_quat)
        np.testing.assert_array_equal(ra.mask, rb.mask)
    assert [x.to_dict() for x in corpus_items(CFG, 4, 6)] != [x.to_dict() for x in a]


def test_an_item_does_not_depend_on_the_corpus_size() -> None:
    assert corpus_items(CFG, 0, 40)[17].to_dict() == sample_item(CFG, 0, 17).to_dict()
    assert [x.to_dict() for x in corpus_items(CFG, 0, 5)] == [x.to_dict() for x in corpus_items(CFG, 0, 9)[:5]]


def test_the_corpus_covers_the_kinds_the_config_asks_for() -> None:
    items = corpus_items(CFG, 0, 150)
    speeds = [x.source["spec"]["speed"] for x in items if x.source["kind"] == "procedural"]
    assert min(speeds) == 0.0 and max(speeds) > 2.3
    assert {x.terrain["kind"] for x in items} == {"flat", "curb", "ramp"}
    assert {x.source["kind"] for x in items} == {"procedural", "shipped"}
    assert set(CFG["masks"]) == {x.mask["kind"] for x in items}
    assert 0.15 < np.mean([x.corruption is not None for x in items]) < 0.45
    assert any(x.source.get("spec", {}).get("stops") for x in items)
    assert any(x.source.get("spec", {}).get("gestures") for x in items)
    assert any(x.source.get("spec", {}).get("start_speed") == 0.0 for x in items)
    assert all(CFG["duration"][0] <= x.window[1] <= CFG["duration"][1] for x in items)


def test_masks_hide_the_named_parts_in_their_windows() -> None:
    m = build_mask({"kind": "x", "hidden": [["legs", 1.0, 2.0], ["whole", 3.0, 3.5]]}, 150)
    legs = [j for j in SKELETON.parts["lower"] if j != 0]
    assert not m[30:60][:, legs].any() and m[30:60][:, 0].all() and m[30:60][:, 9:].all()
    assert not m[90:105].any() and m[:30].all() and m[105:].all()


def test_terrains_and_perceived_corruption() -> None:
    curb = build_terrain({"kind": "curb", "height": 0.1, "x_up": 2.0, "x_down": 5.0})
    h = curb.height_at(np.array([[1.0, 0.0], [3.0, 1.0], [6.0, -1.0]]))
    np.testing.assert_allclose(h, [0.0, 0.1, 0.0])
    ramp = build_terrain({"kind": "ramp", "grade": 0.1, "x_start": 1.0, "run": 2.0, "top": 1.0, "down": True})
    np.testing.assert_allclose(ramp.height_at(np.array([[2.0, 0.0], [3.5, 0.0], [5.0, 0.0]])), [0.1, 0.2, 0.1], atol=1e-9)
    assert build_terrain({"kind": "flat"}) is None
    item = next(x for x in corpus_items(CFG, 0, 60) if x.corruption and x.mask["hidden"])
    clean = build_reference(type(item).from_dict({**item.to_dict(), "corruption": None}))
    noisy = build_reference(item)
    jitter = np.linalg.norm(noisy.clip.root_pos[:, :2] - clean.clip.root_pos[:, :2], axis=1)
    assert 0.005 < jitter.mean() < 0.3
    np.testing.assert_array_equal(noisy.mask, clean.mask)
