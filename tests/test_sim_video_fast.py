"""The fast video path (rtrkit.sim.video): the shared GIF palette keeps every frame and the
label colours, and reusing a render for frames whose angles did not change does not change
the video (against rendering every frame)."""

from __future__ import annotations

import numpy as np
import pytest

from rtrkit.export.sim import offscreen_gl_problem

pytest.importorskip("PIL")


def test_save_gif_keeps_frames_and_label_colours(tmp_path):
    import imageio.v2 as imageio

    from rtrkit.sim.video import save_gif

    rng = np.random.default_rng(3)
    frames = []
    for k in range(12):
        f = np.full((40, 60, 3), (200, 210, 230), np.uint8)  # a sky-like background
        f[10 + k : 20 + k, 5 + 3 * k : 15 + 3 * k] = (80, 140, 250)  # a moving blue block
        f[30:, :] = rng.integers(100, 140, (10, 60, 1), dtype=np.uint8)  # a grey floor
        frames.append(f)
    frames[-1][0:5, :] = (220, 40, 40)  # the alarm label colour, in one frame only
    out = tmp_path / "v.gif"
    save_gif(out, frames, fps=20)
    back = [np.asarray(f)[..., :3].astype(int) for f in imageio.mimread(out)]
    assert len(back) == len(frames) and back[0].shape == (40, 60, 3)
    # the red label survives the shared palette exactly enough to read as red
    assert np.abs(back[-1][0:5] - (220, 40, 40)).max() <= 8
    # the block moves in the decoded frames, as in the input
    for k in (0, 6, 11):
        assert np.abs(back[k][12 + k, 8 + 3 * k] - (80, 140, 250)).max() <= 12


@pytest.mark.skipif(offscreen_gl_problem() is not None, reason=f"{offscreen_gl_problem()}")
def test_reused_renders_match_rendering_every_frame(tmp_path):
    pytest.importorskip("mujoco")
    import imageio.v2 as imageio

    from rtrkit.planning.planner import plan as make_plan
    from rtrkit.sim.replay import replay
    from rtrkit.sim.video import write_video

    res = replay(make_plan("narrow-gap", statics=False))
    a = write_video(res, tmp_path / "reuse.gif", fps=4)
    b = write_video(res, tmp_path / "every.gif", fps=4, reuse_tol_deg=0.0)
    fa, fb = imageio.mimread(a), imageio.mimread(b)
    assert len(fa) == len(fb) >= 10
    for x, y in zip(fa, fb, strict=True):
        # the same picture: at most a few pixels differ (palette rounding), none by much
        d = np.abs(x[..., :3].astype(int) - y[..., :3].astype(int)).max(axis=2)
        assert (d > 24).mean() < 1e-3
    # and it shows the motion
    assert np.abs(fa[-1].astype(float) - fa[0]).mean() > 0.1
