import io
import os
import pickle
import zipfile

import numpy as np
import pytest

from occbench.errors import OccbenchError
from occbench.libero import data
from occbench.libero.init_file import InitFileError, load_init_states

torch = pytest.importorskip("torch")


def _torch_zip(path, payload: bytes):
    """A file laid out as torch.save's zip (archive/data.pkl, archive/version)."""
    with zipfile.ZipFile(path, "w") as z:
        z.writestr("archive/data.pkl", payload)
        z.writestr("archive/version", "3\n")
    return path


def test_a_torch_saved_array_loads_as_torch_load_gives_it(tmp_path):
    states = np.random.default_rng(3).normal(size=(5, 17))
    path = tmp_path / "t.pruned_init"
    torch.save(states, path)
    got = load_init_states(path)
    assert got.dtype == np.float64 and got.shape == (5, 17)
    assert np.array_equal(got, torch.load(path, weights_only=False))


@pytest.mark.skipif(not data.available(), reason="hf-libero wheel not cached (make setup)")
@pytest.mark.parametrize("suite", ["libero_spatial", "libero_10"])
def test_a_real_libero_file_loads_to_torch_loads_array(suite):
    bddl = data.bddl_files(suite)[0]
    path = data.init_file(suite, bddl.stem)
    got = load_init_states(path)
    want = torch.load(path, weights_only=False)
    assert got.shape == want.shape and got.shape[0] == 50
    assert np.array_equal(got, want)


class _Evil:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_a_pickle_calling_os_system_is_refused_and_never_runs(tmp_path):
    marker = tmp_path / "pwned"
    path = _torch_zip(tmp_path / "evil.pruned_init", pickle.dumps(_Evil(marker), protocol=2))
    with pytest.raises(InitFileError) as e:
        load_init_states(path)
    msg = str(e.value)
    assert msg.startswith(str(path)) and "\n" not in msg
    assert ("posix.system" in msg) or ("os.system" in msg)
    assert not marker.exists()
    assert isinstance(e.value, OccbenchError)


def test_codecs_encode_with_another_codec_is_refused(tmp_path):
    class Rot:
        def __reduce__(self):
            return (__import__("_codecs").encode, ("abc", "rot13"))

    path = _torch_zip(tmp_path / "rot.pruned_init", pickle.dumps(Rot(), protocol=2))
    with pytest.raises(InitFileError, match="not a pickled numpy array"):
        load_init_states(path)


def test_a_torch_tensor_is_refused(tmp_path):
    path = tmp_path / "tensor.pruned_init"
    torch.save(torch.zeros(2, 3), path)
    with pytest.raises(InitFileError, match="refused to load global torch"):
        load_init_states(path)


def test_an_array_of_the_wrong_shape_is_refused(tmp_path):
    buf = io.BytesIO()
    pickle.dump(np.zeros(4), buf, protocol=2)
    path = _torch_zip(tmp_path / "flat.pruned_init", buf.getvalue())
    with pytest.raises(InitFileError, match=r"holds ndarray \(4,\), not an \(n, d\) array"):
        load_init_states(path)


def test_not_a_pickle_is_one_line(tmp_path):
    path = _torch_zip(tmp_path / "junk.pruned_init", b"not a pickle at all")
    with pytest.raises(InitFileError, match="junk.pruned_init: not a pickled numpy array"):
        load_init_states(path)
