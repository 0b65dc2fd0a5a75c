"""An occbench dataset rewritten in LeRobot's LIBERO layout: keys, orientation, values."""

import numpy as np
import pytest
from lerobot_tiny import collect_dataset

from occbench.dataset.format import open_lerobot
from occbench.libero.export import ExportError, export


@pytest.fixture(scope="module")
def occ_dataset(tmp_path_factory):
    return collect_dataset(tmp_path_factory.mktemp("occ") / "bowl", episodes=1, max_steps=6)


def _hwc(t):
    return (t.numpy().transpose(1, 2, 0) * 255).round().astype(np.int16)


def test_export_renames_orients_and_drops_sim_state(occ_dataset, tmp_path):
    out = export(occ_dataset, tmp_path / "libero", progress=False)
    src, dst = open_lerobot(occ_dataset), open_lerobot(out)
    assert sorted(k for k in dst.meta.features if k.startswith("observation")) == [
        "observation.images.image", "observation.images.image2", "observation.state"
    ]
    assert dst.num_frames == src.num_frames and dst.num_episodes == 1
    a, b = src[3], dst[3]
    assert np.array_equal(a["observation.state"].numpy(), b["observation.state"].numpy())
    assert np.array_equal(a["action"].numpy(), b["action"].numpy())
    assert b["task"] == a["task"]
    view, exported = _hwc(a["observation.images.agentview"]), _hwc(b["observation.images.image"])
    mirrored, unmirrored = (np.abs(exported - v).mean() for v in (view[:, ::-1], view))
    assert mirrored < 6 and mirrored < unmirrored / 3  # re-encoding moves a few grey levels
    wrist, image2 = _hwc(a["observation.images.wrist"]), _hwc(b["observation.images.image2"])
    assert np.abs(image2 - wrist[:, ::-1]).mean() < 6


def test_an_existing_destination_is_refused(occ_dataset, tmp_path):
    (tmp_path / "there").mkdir()
    with pytest.raises(ExportError, match="already exists"):
        export(occ_dataset, tmp_path / "there", progress=False)


def test_a_folder_that_is_no_dataset_is_one_line(tmp_path):
    with pytest.raises(ExportError, match="not a LeRobot dataset") as e:
        export(tmp_path / "nothing", tmp_path / "out", progress=False)
    assert "\n" not in str(e.value)
