"""The inversion as a movie (casshell.animate, casshell animate): the path followed
against the branch's own folds, Maxwell points and equilibria; the GIF's frames and
size read back with Pillow; the .mp4 written or refused; the command's exit codes."""
import shutil

import numpy as np
import pytest

import casshell
from casshell.app.cli import main
from casshell.continuation.equilibrium import as_solution
from casshell.viz import animate as anim
from casshell.viz.shapes import _surfaces

PIL = pytest.importorskip("PIL.Image")
pytest.importorskip("matplotlib")


@pytest.fixture(scope="module")
def free(lb_branch_64):
    return lb_branch_64


@pytest.fixture(scope="module")
def touching():
    return casshell.trace("volvox", "large-bending", "k", 0.0, 8.0, n=64, params={"w": 0.8},
                          levels=1, contact=True, progress=False)


def _jumps(parts):
    return [p for p in parts if p[0] == "jump"]


def test_quasistatic_jumps_at_the_fold_to_the_other_stable_piece(touching):
    assert len(touching.folds) == 2
    parts = anim._quasistatic(touching)
    (jump,) = _jumps(parts)
    _, a, b, label = jump
    fold = max(touching.folds, key=lambda f: f.value)  # the stable lower piece ends here
    assert a.value == pytest.approx(fold.value, abs=1e-12)
    assert a.d == pytest.approx(fold.d, abs=1e-12)
    assert b.value == pytest.approx(fold.value, abs=1e-12)
    assert label == f"jump at the fold k = {fold.value:.4g}"
    # the other stable equilibrium at that k (an independent look-up of the branch)
    eqs = [e for e in casshell.equilibria_at(touching, fold.value) if e.n_negative == 0]
    upper = max(eqs, key=lambda e: e.d)
    assert b.d == pytest.approx(upper.d, abs=2e-3)
    assert b.d > a.d + 0.1
    # k never decreases along the quasistatic path, and it reaches the end of the branch
    ks = [q.value for p in parts if p[0] == "run" for q in p[1]]
    assert np.all(np.diff(ks) >= -1e-12)
    assert ks[-1] == pytest.approx(touching.values().max())


def test_lowest_jumps_at_the_maxwell_point(free):
    (m,) = casshell.maxwell_points(free)
    parts = anim._lowest(free)
    (jump,) = _jumps(parts)
    _, a, b, label = jump
    assert a.value == b.value == pytest.approx(m.value)
    assert "Maxwell point" in label
    # d on either side: the traced points interpolated, against the Newton solves
    assert a.d == pytest.approx(m.d_from, abs=5e-3)
    assert b.d == pytest.approx(m.d_to, abs=5e-3)
    # it follows the lowest-energy equilibrium (Newton solves at k, independent of the
    # path's interpolation) where three coexist: below the Maxwell point the less
    # invaginated one, above it the more invaginated one
    lo, hi = sorted(f.value for f in free.folds)
    runs = [p[1] for p in parts if p[0] == "run"]
    for k, run in ((0.5 * (lo + m.value), runs[0]), (0.5 * (m.value + hi), runs[1])):
        eqs = casshell.equilibria_at(free, k)
        assert len(eqs) == 3
        lowest = next(e for e in eqs if e.lowest)
        assert anim._at(run, k).d == pytest.approx(lowest.d, abs=2e-3)
    assert runs[0][-1].d < runs[1][0].d
    ks = [q.value for p in parts if p[0] == "run" for q in p[1]]
    assert np.all(np.diff(ks) >= -1e-12)


def test_frames_equal_arclength_and_jump_frames(free):
    parts = anim._lowest(free)
    scale = (float(np.ptp(free.values())), float(np.ptp(free.column("d"))))
    plan = anim._frames(parts, scale, 20, 4)
    assert len(plan) == 20
    jumps = [node for node, label in plan if label]
    assert len(jumps) == 4
    run = [node for node, label in plan if not label]
    steps = [np.hypot((b.value - a.value) / scale[0], (b.d - a.d) / scale[1])
             for a, b in zip(run[:-1], run[1:])]
    # equal steps except the one across the jump (the jump's frames are apart)
    big = int(np.argmax(steps))
    rest = np.delete(steps, big)
    assert np.ptp(rest) < 0.05 * np.mean(rest)
    for node in jumps:  # the interpolated shapes sit on the jump
        assert node.value == pytest.approx(jumps[0].value)
    with pytest.raises(casshell.InputError, match="too few"):
        anim._frames(parts, scale, 5, 4)


def test_gif_frames_and_size(free, tmp_path):
    calls = []
    out = casshell.animate(free, tmp_path / "inv.gif", frames=9, dpi=40, figsize=(6.0, 3.0),
                           jump_frames=2, progress=lambda v, note: calls.append(v))
    with PIL.open(out) as im:
        assert im.format == "GIF"
        assert im.n_frames == 9
        assert im.size == (240, 120)
    assert calls == list(range(1, 10))


def test_quasistatic_gif_with_contact(touching, tmp_path):
    out = casshell.animate(touching, tmp_path / "q.gif", path_kind="quasistatic", frames=7,
                           dpi=30, figsize=(6.0, 3.0), jump_frames=2, progress=False)
    with PIL.open(out) as im:
        assert (im.n_frames, im.size) == (7, (180, 90))


def test_contact_thickness_is_the_band_drawn(touching):
    """The band drawn is h0 = t / (f0s f0phi): on a branch with contact, the solution's
    own deformed thickness."""
    sol = as_solution(touching, len(touching.points) - 1)
    assert sol.thickness is not None
    np.testing.assert_allclose(_surfaces(sol)[3], sol.thickness, rtol=1e-12)


def test_mp4_written_or_refused(free, tmp_path, monkeypatch):
    path = tmp_path / "inv.mp4"
    if shutil.which("ffmpeg"):
        out = casshell.animate(free, path, frames=4, jump_frames=1, dpi=30, progress=False)
        assert out.stat().st_size > 0
    monkeypatch.setattr(anim.shutil, "which", lambda name: None)
    with pytest.raises(casshell.InputError, match=r"ffmpeg.*\.gif works"):
        casshell.animate(free, path, frames=4, progress=False)


def test_bad_input(free, tmp_path):
    import copy

    with pytest.raises(casshell.InputError, match="path_kind"):
        casshell.animate(free, tmp_path / "a.gif", path_kind="upwards")
    with pytest.raises(casshell.InputError, match=r"\.gif or \.mp4"):
        casshell.animate(free, tmp_path / "a.avi")
    with pytest.raises(casshell.InputError, match="frames must be a whole number >= 2"):
        casshell.animate(free, tmp_path / "a.gif", frames=1)
    with pytest.raises(casshell.InputError, match="fps"):
        casshell.animate(free, tmp_path / "a.gif", fps=0)
    bare = copy.copy(free)
    bare.states = []
    with pytest.raises(casshell.InputError, match="no states"):
        casshell.animate(bare, tmp_path / "a.gif")
    assert not list(tmp_path.iterdir())  # nothing written


def _code(argv):
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


def test_command_line(tmp_path, capsys, monkeypatch):
    gif = tmp_path / "cli.gif"
    base = ["animate", "volvox", "--set", "w=0.8", "--n", "64", "--stop", "8"]
    assert _code(base + ["--frames", "6", "--path", "quasistatic", "--out", str(gif)]) == 0
    assert "wrote" in capsys.readouterr().out
    with PIL.open(gif) as im:
        assert im.n_frames == 6
    monkeypatch.setattr(anim.shutil, "which", lambda name: None)
    assert _code(base + ["--out", str(tmp_path / "cli.mp4")]) == 2
    assert "ffmpeg" in capsys.readouterr().err
    assert _code(base + ["--out", str(tmp_path / "cli.avi")]) == 2
    assert _code(base + ["--frames", "1", "--out", str(gif)]) == 2
    assert _code(base + ["--path", "upwards", "--out", str(gif)]) == 2
    assert _code(base + ["--set", "k=1", "--out", str(gif)]) == 2
