import json

import numpy as np
import pytest

from ollie_env.reference import SCHEMA, ReferenceError, ReferenceMotion
from tests.helpers import arrays_equal, sketch_reference


@pytest.fixture(scope="module")
def ref():
    return sketch_reference("SO")


def test_round_trip_without_pickle(ref, tmp_path):
    path = ref.save(tmp_path / "so.npz")
    with np.load(path, allow_pickle=False) as data:
        assert set(SCHEMA) <= set(data.files)
    back = ReferenceMotion.load(path)
    assert arrays_equal(back.arrays, ref.arrays)
    assert back.meta["manoeuvre"] == "SO"
    assert back.meta["settings"]["nodes"] == ref.nodes


def test_shapes_and_names(ref):
    n = ref.nodes
    assert ref["q"].shape == (n, 11) and ref["u"].shape == (n, 5)
    assert ref["body_pos"].shape == (n, 7, 2)
    assert "board" in ref["body_names"].tolist()
    assert ref["contact_surface"].tolist() == ["ground"] * 4 + ["deck"] * 2
    assert np.allclose(np.linalg.norm(ref["contact_normal"], axis=2), 1.0)
    assert ref["impact_nodes"].tolist() == [20]


def _corrupt(ref, tmp_path, change):
    path = ref.save(tmp_path / "bad.npz")
    with np.load(path, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    change(arrays)
    np.savez(path, **arrays)
    return path


def test_missing_array_is_named(ref, tmp_path):
    path = _corrupt(ref, tmp_path, lambda a: a.pop("contact_force"))
    with pytest.raises(ReferenceError, match="contact_force"):
        ReferenceMotion.load(path)


def test_wrong_shape_is_reported(ref, tmp_path):
    path = _corrupt(ref, tmp_path, lambda a: a.__setitem__("dq", a["dq"][:, :5]))
    with pytest.raises(ReferenceError, match="dq"):
        ReferenceMotion.load(path)


def test_unknown_version_is_rejected(ref, tmp_path):
    def bump(arrays):
        meta = json.loads(str(arrays["meta"]))
        meta["format_version"] = 99
        arrays["meta"] = np.array(json.dumps(meta))

    with pytest.raises(ReferenceError, match="version 99"):
        ReferenceMotion.load(_corrupt(ref, tmp_path, bump))


def test_failed_write_leaves_no_file(ref, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(OSError):
        ref.save(tmp_path / "x.npz")
    assert list(tmp_path.iterdir()) == []


def test_interpolation_hits_nodes(ref):
    t = ref["t"][[3, 7]]
    assert np.allclose(ref.interpolate(t, "q"), ref["q"][[3, 7]])


def test_atomic_write_leaves_nothing_behind_on_failure(tmp_path):
    from ollie_env.atomic import atomic_path

    target = tmp_path / "out.json"
    target.write_text("old")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        tmp.write_text("half")
        raise RuntimeError("interrupted")
    assert target.read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out.json"]
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new" and (target.stat().st_mode & 0o777) == 0o644
