"""Storing time series: what ``np.load`` reads back, and the same bytes every time."""

import zipfile

import numpy as np

from hristudy.core.results import save_arrays


def test_stored_arrays_load_back_identical(tmp_path):
    rng = np.random.default_rng(3)
    arrays = {
        "noise": rng.normal(size=(3000, 2)),  # float64 noise: barely compresses
        "zeros": np.zeros(3000),
        "cov": np.tile(np.eye(4), (500, 1, 1)),
        "flags": rng.random(100) > 0.5,
        "labels": np.array(["left", "right", "stop"]),
        "scalar": np.float64(2.5),
        "empty": np.empty((0, 3)),
        "extra.dotted": np.arange(7, dtype=np.int32),
    }
    path = tmp_path / "trial-0.npz"
    save_arrays(path, arrays)
    with np.load(path) as data:
        assert data.files == list(arrays)  # same names, same order
        for name, value in arrays.items():
            assert data[name].dtype == np.asarray(value).dtype, name
            assert data[name].shape == np.shape(value), name
            assert np.array_equal(data[name], value), name
    with zipfile.ZipFile(path) as archive:
        kinds = {i.filename: i.compress_type for i in archive.infolist()}
    assert kinds["noise.npy"] == zipfile.ZIP_STORED
    assert kinds["zeros.npy"] == kinds["cov.npy"] == zipfile.ZIP_DEFLATED
    # smaller than the raw arrays, about as small as numpy's own compressed file
    raw, ours = tmp_path / "raw.npz", path.stat().st_size
    np.savez(raw, **arrays)
    np.savez_compressed(tmp_path / "numpy.npz", **arrays)
    assert ours < raw.stat().st_size
    assert ours < 1.2 * (tmp_path / "numpy.npz").stat().st_size


def test_same_arrays_same_bytes(tmp_path):
    arrays = {"t": np.arange(500) * 0.05, "x": np.sin(np.arange(500.0))}
    save_arrays(tmp_path / "a.npz", arrays)
    save_arrays(tmp_path / "b.npz", {k: v.copy() for k, v in arrays.items()})
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
