"""A clip file's storage: float32 on disk, float64 in memory, keypoints optional."""

from __future__ import annotations

import numpy as np

from quadinspect.motion.clip import STORAGE_DTYPE, load_clip
from quadinspect.motion.library import load_library_clip


def test_saved_clip_reads_back_at_float32_precision(tmp_path):
    clip = load_library_clip("a1_walk")
    clip.root_pos = clip.root_pos + 1e-3 * np.sin(np.arange(clip.num_frames))[:, None]  # float64 digits to lose
    path = clip.save(tmp_path / "c.npz")
    raw = np.load(path)
    assert {raw[k].dtype for k in ("root_pos", "root_quat", "joint_pos", "keypoints")} == {np.dtype(STORAGE_DTYPE)}
    assert raw["fps"].dtype == np.float64
    back = load_clip(path)
    assert back.root_pos.dtype == np.float64 and back.fps == clip.fps
    np.testing.assert_allclose(back.root_pos, clip.root_pos, atol=1e-6, rtol=0)
    np.testing.assert_allclose(back.joint_pos, clip.joint_pos, atol=1e-6, rtol=0)
    np.testing.assert_allclose(back.keypoints, clip.keypoints, atol=1e-6, rtol=0)
    assert np.abs(np.linalg.norm(back.root_quat, axis=-1) - 1).max() < 1e-12  # renormalised on load
    assert not np.array_equal(back.root_pos, clip.root_pos)  # the file really is float32


def test_keypoints_can_be_left_out_of_the_file(tmp_path):
    clip = load_library_clip("a1_walk")
    with_kp = clip.save(tmp_path / "a.npz")
    without = clip.save(tmp_path / "b.npz", keypoints=False)
    assert load_clip(without).keypoints is None and load_clip(with_kp).keypoints is not None
    assert without.stat().st_size < 0.8 * with_kp.stat().st_size
