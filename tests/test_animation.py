"""Tests of :mod:`lib.animation`: what each frame shows, and the player's HTML.

A frame is checked by its data, not its pixels: after ``player.draw(k)`` the artists hold
what frame k shows (the rod's end, the values drawn, the arrows' lengths), and each is compared
with the input computed independently here (the rod at angle theta ends at (sin theta,
cos theta); the standard deviation of the two-action estimate is the chapter's closed form).
The HTML is checked for what the book needs of it: fixed ids, the frame count, no autoplay and
no loop, labelled controls, nothing from the network, and frame k's image being the figure
drawn at k.
"""

from __future__ import annotations

import configparser
import io
import math
import re
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import lib
from lib import animation, grid, pendulum
from lib.plotting import use_book_style

BOOK_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True, scope="module")
def book_style():
    """The book's style for this module's figures, and matplotlib's own again after it."""
    import matplotlib

    with matplotlib.rc_context():
        use_book_style()
        yield


def small_pendulum(name="pendulum_test", frames=6, **options):
    times = 0.2 * np.arange(frames)
    exact = pendulum.swing_from_rest(0.3, times)
    euler = pendulum.simulate([0.3, 0.0], 2 * (frames - 1), 0.1)[::2]
    angles = {"exact": exact[:, 0], "Euler": euler[:, 0]}
    player = animation.pendulum_player(angles, times, name=name, caption="Two rods.", alt="Two rods from 0.3 rad.",
                                       **options)
    return player, angles, times


# ----------------------------------------------------------------------------- the player


def test_player_rejects_bad_arguments():
    player, angles, times = small_pendulum()
    for bad in ("Pendulum", "9lives", "a-b", "x" * 41, ""):
        with pytest.raises(ValueError, match="name"):
            animation.pendulum_player(angles, times, name=bad, caption="c", alt="a")
    with pytest.raises(ValueError, match="still"):
        animation.pendulum_player(angles, times, name="p", caption="c", alt="a", still=len(times))
    with pytest.raises(ValueError, match="alt"):
        animation.pendulum_player(angles, times, name="p", caption="c", alt="  ")
    with pytest.raises(ValueError, match="k must be a frame index"):
        player.draw(len(times))


def test_pendulum_player_rejects_data_that_does_not_match_the_times():
    times = np.arange(4.0)
    with pytest.raises(ValueError, match=r"angles\['a'\] must have shape \(4,\)"):
        animation.pendulum_player({"a": np.zeros(5)}, times, name="p", caption="c", alt="a")
    with pytest.raises(ValueError, match="increasing"):
        animation.pendulum_player({"a": np.zeros(4)}, times[::-1], name="p", caption="c", alt="a")
    with pytest.raises(TypeError, match="dict"):
        animation.pendulum_player(np.zeros(4), times, name="p", caption="c", alt="a")


def test_each_rod_in_frame_k_is_at_the_trajectorys_angle_at_step_k():
    player, angles, times = small_pendulum(frames=8)
    assert player.n_frames == 8
    for k in range(player.n_frames):
        player.draw(k)
        for label, theta in angles.items():
            (rod,) = player.artists["rods"][label]
            x, y = rod.get_data()
            assert x[0] == y[0] == 0.0
            np.testing.assert_allclose([x[1], y[1]], [math.sin(theta[k]), math.cos(theta[k])], atol=1e-15)
            (trace,) = player.artists["traces"][label]
            np.testing.assert_array_equal(trace.get_ydata(), theta[: k + 1])
            np.testing.assert_array_equal(trace.get_xdata(), times[: k + 1])
        assert player.artists["marker"].get_xdata()[0] == times[k]
        assert player.frame_labels[k] == f"t = {times[k]:.2f} s"


def test_a_batch_of_paths_draws_one_rod_per_path():
    rng = np.random.default_rng(3)
    fan = pendulum.simulate(np.zeros((5, 2)) + [0.02, 0.0], 20, 0.01, sigma=[0.002, 0.05], rng=rng)[::4]
    times = 0.04 * np.arange(fan.shape[0])
    energy = 0.5 * fan[..., 1] ** 2 + 9.81 * np.cos(fan[..., 0])
    player = animation.pendulum_player({"paths": fan[..., 0]}, times, trace={"energy": energy}, name="fan",
                                       caption="c", alt="a")
    for k in (0, 3, fan.shape[0] - 1):
        player.draw(k)
        rods = player.artists["rods"]["paths"]
        assert len(rods) == 5
        for j, rod in enumerate(rods):
            np.testing.assert_allclose(rod.get_data()[0][1], math.sin(fan[k, j, 0]), atol=1e-15)
        for j, line in enumerate(player.artists["traces"]["energy"]):
            np.testing.assert_array_equal(line.get_ydata(), energy[: k + 1, j])


def test_backward_recursion_frame_j_shows_V_at_K_minus_j_and_the_table_filled_from_the_deadline():
    walk = lib.gridworld(p=0.2, size=2)
    K = 5
    V, policy = lib.backward_recursion(walk.P, -walk.r, K, terminal=np.arange(4.0), minimize=True)
    player = animation.backward_recursion_player(V, policy, action_names=list(grid.ACTIONS), name="dp",
                                                 caption="c", alt="a")
    assert player.n_frames == K + 1 and player.still == K
    for j in range(K + 1):
        player.draw(j)
        t = K - j
        np.testing.assert_array_equal(player.artists["value"].get_ydata(), V[t])
        shown = player.artists["table"].get_array()
        assert shown.shape == (4, K)
        filled = ~np.ma.getmaskarray(shown)
        assert np.all(filled[:, t:]) and not np.any(filled[:, :t])
        np.testing.assert_array_equal(shown[:, t:].filled(-1), policy[t:].T)
        assert player.frame_labels[j] == f"t = {t}"
    with pytest.raises(ValueError, match="policy must be an integer array of shape"):
        animation.backward_recursion_player(V, policy[1:], action_names=list(grid.ACTIONS), name="dp",
                                            caption="c", alt="a")
    with pytest.raises(ValueError, match="action_names"):
        animation.backward_recursion_player(V, policy, action_names=["a", "b"], name="dp", caption="c", alt="a")


def _episodes():
    policy = lib.DirectPolicy(16, 4)
    right_then_down = np.eye(4)[[2 if s % 4 < 3 else 1 for s in range(16)]]
    return {
        "p = 0": lib.sample_trajectories(lib.gridworld(0.0), policy, right_then_down, 20, 3,
                                         np.random.default_rng(5)),
        "p = 0.4": lib.sample_trajectories(lib.gridworld(0.4), policy, right_then_down, 20, 3,
                                           np.random.default_rng(5)),
    }


def test_gridworld_frame_t_shows_the_agent_in_s_t_and_the_intended_and_actual_moves():
    episodes = _episodes()
    player = animation.gridworld_episodes_player(episodes, name="episodes", caption="c", alt="a", index=1)
    lengths = {label: int(traj.mask[1].sum()) for label, traj in episodes.items()}
    assert player.n_frames == max(lengths.values()) + 1
    seen = {"slip": 0, "as intended": 0}
    for t in range(player.n_frames):
        player.draw(t)
        for label, traj in episodes.items():
            parts = player.artists[label]
            k = min(t, lengths[label])
            s = int(traj.states[1, k])
            row, col = grid.coords(s)
            assert parts["agent"].get_data() == ([col], [row])
            if k == 0:
                assert not parts["intended"].get_visible()
                continue
            before, action = int(traj.states[1, k - 1]), int(traj.actions[1, k - 1])
            r0, c0 = grid.coords(before)
            dr, dc = grid.MOVES[action]
            np.testing.assert_allclose(parts["intended"].get_offsets(), [[c0, r0]])
            np.testing.assert_allclose([parts["intended"].U[0], parts["intended"].V[0]], [0.45 * dc, 0.45 * dr])
            slipped = s != grid.move(before, action)
            assert parts["moved"].get_linestyle() == ("--" if slipped else "-")
            seen["slip" if slipped else "as intended"] += 1
    assert seen["slip"] > 0 and seen["as intended"] > 0, seen


def test_gridworld_player_rejects_what_is_not_a_grid_episode():
    with pytest.raises(TypeError, match="Trajectories"):
        animation.gridworld_episodes_player({"a": np.zeros((3, 4))}, name="g", caption="c", alt="a")
    with pytest.raises(ValueError, match="index"):
        animation.gridworld_episodes_player(_episodes(), name="g", caption="c", alt="a", index=3)


def test_policy_slider_frame_k_shows_the_density_and_scores_at_parameter_k():
    gauss = lib.GaussianPolicy(2, 1)
    spreads = np.array([0.2, 0.5, 1.0])
    a = np.linspace(-2, 2, 41)
    state = np.zeros((a.size, 2))
    thetas = [gauss.pack(W=[[-2.0, -0.5]], b=[0.3], log_std=[np.log(sd)]) for sd in spreads]
    density = np.array([np.exp(gauss.log_prob(th, state, a[:, None])) for th in thetas])
    scores = np.array([gauss.grad_log_prob(th, state, a[:, None]) for th in thetas])
    components = {"mean": scores[:, :, 2], "log spread": scores[:, :, 3]}
    player = animation.policy_slider_player(spreads, a, density, components, name="spread", caption="c", alt="a")
    for k, sd in enumerate(spreads):
        player.draw(k)
        z = (a - 0.3) / sd
        gaussian = np.exp(-(z**2) / 2) / (sd * np.sqrt(2 * np.pi))
        np.testing.assert_allclose(player.artists["density"].get_ydata(), gaussian, rtol=1e-12)
        np.testing.assert_allclose(player.artists["scores"]["mean"].get_ydata(), z / sd, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(player.artists["scores"]["log spread"].get_ydata(), z**2 - 1, atol=1e-12)
    with pytest.raises(ValueError, match="densities"):
        animation.policy_slider_player(spreads, a, density[:, :-1], {"m": scores[:, :, 2]}, name="s", caption="c",
                                       alt="a")


def test_two_action_law_frame_k_shows_the_two_point_law_and_the_closed_form_spread():
    R1, R2 = 2.0, -1.0
    theta = np.linspace(0.1, 0.9, 9)
    values = np.column_stack([R1 / theta, -R2 / (1 - theta)])
    probs = np.column_stack([theta, 1 - theta])
    b = (1 - theta) * R1 + theta * R2
    shifted = np.column_stack([(R1 - b) / theta, -(R2 - b) / (1 - theta)])
    player = animation.estimator_law_player(theta, {"plain": (values, probs), "best": (shifted, probs)},
                                            np.full(theta.size, R1 - R2), name="law", caption="c", alt="a")
    closed_form = np.sqrt(R1**2 / theta + R2**2 / (1 - theta) - (R1 - R2) ** 2)
    for k in range(theta.size):
        player.draw(k)
        x, y = player.artists["tops"]["plain"].get_data()
        np.testing.assert_allclose(x, values[k])
        np.testing.assert_allclose(y, probs[k])
        xs, ys = player.artists["stems"]["plain"].get_data()
        np.testing.assert_allclose(xs.reshape(2, 3)[:, :2], np.repeat(values[k][:, None], 2, axis=1))
        np.testing.assert_allclose(ys.reshape(2, 3)[:, :2], np.column_stack([[0, 0], probs[k]]))
        np.testing.assert_allclose(player.artists["tops"]["best"].get_data()[0], [R1 - R2] * 2)
        assert player.artists["spread"]["plain"].get_ydata()[0] == pytest.approx(closed_form[k], rel=1e-12)
        assert player.artists["spread"]["best"].get_ydata()[0] == pytest.approx(0.0, abs=1e-12)
        assert player.artists["exact"].get_xdata()[0] == R1 - R2
    with pytest.raises(ValueError, match="probabilities"):
        animation.estimator_law_player(theta, {"bad": (values, probs * 0.9)}, np.zeros(theta.size), name="law",
                                       caption="c", alt="a")


def test_reinforce_frame_k_shows_iterate_k_arrows_values_and_the_curve_so_far():
    mdp = lib.gridworld(0.2)
    softmax = lib.SoftmaxPolicy(16, 4)
    rng = np.random.default_rng(0)
    thetas = [softmax.init(rng, scale=s) for s in (0.0, 1.0, 3.0)]
    probs = np.array([softmax.probs(th) for th in thetas])
    values = np.array([lib.policy_values(mdp, softmax, th, 10)[0][0] for th in thetas])
    returns = np.linspace(0.1, 0.5, 11)
    player = animation.reinforce_grid_player([0, 4, 10], probs, values, returns, optimum=0.55, name="rf",
                                             caption="c", alt="a")
    moves = np.array(grid.MOVES, float)
    for k, i in enumerate([0, 4, 10]):
        player.draw(k)
        np.testing.assert_array_equal(player.artists["values"].get_array(), values[k].reshape(4, 4))
        assert [t.get_text() for t in player.artists["numbers"]] == [f"{v:.2f}" for v in values[k]]
        arrows = player.artists["arrows"]
        U, V = np.asarray(arrows.U).reshape(16, 4), np.asarray(arrows.V).reshape(16, 4)
        hidden = np.ma.getmaskarray(np.ma.array(arrows.U, mask=arrows.Umask)).reshape(16, 4)
        expected = 0.42 * probs[k]
        expected[15] = 0.0
        assert np.all(hidden == (expected <= 0.02))
        np.testing.assert_allclose(U[~hidden], (expected * moves[None, :, 1])[~hidden])
        np.testing.assert_allclose(V[~hidden], (expected * moves[None, :, 0])[~hidden])
        np.testing.assert_array_equal(player.artists["curve"].get_ydata(), returns[: i + 1])
    with pytest.raises(ValueError, match="iterations must increase"):
        animation.reinforce_grid_player([0, 4, 11], probs, values, returns, name="rf", caption="c", alt="a")


# ----------------------------------------------------------------------------- the HTML


@pytest.fixture(scope="module")
def built():
    player, angles, times = small_pendulum(frames=5, still=3)
    return player, player.to_html()


def test_the_html_is_the_same_every_time_and_its_ids_are_the_players_name(built):
    player, html = built
    again, _, _ = small_pendulum(frames=5, still=3)
    assert again.to_html() == html
    assert not re.search(r"[0-9a-f]{32}", html)
    for element in ("_anim_img_pendulum_test", "_anim_slider_pendulum_test", "_anim_loop_select_pendulum_test",
                    "anim_pendulum_test = new Animation("):
        assert element in html
    assert 'id="player-pendulum_test"' in html


def test_the_html_holds_every_frame_once_and_frame_k_is_the_figure_drawn_at_k(built):
    player, html = built
    frames = animation.frame_data(html)
    assert len(frames) == player.n_frames == 5
    assert f"new Array({player.n_frames})" in html and f'data-frames="{player.n_frames}"' in html
    k = 2
    player.draw(k)
    buffer = io.BytesIO()
    player.figure.savefig(buffer, format="png", dpi=player.dpi)
    drawn = np.asarray(Image.open(buffer).convert("RGB"), dtype=int)
    shown = np.asarray(Image.open(io.BytesIO(animation.decode_frame(frames[k]))).convert("RGB"), dtype=int)
    assert shown.shape == drawn.shape == (306, 720, 3)
    assert np.abs(shown - drawn).max() <= 16, "the palette frame strays from matplotlib's colours"
    other = np.asarray(Image.open(io.BytesIO(animation.decode_frame(frames[k + 1]))).convert("RGB"), dtype=int)
    assert np.abs(other - drawn).max() > 100, "frames k and k + 1 look alike: the check could not tell them apart"


def test_nothing_plays_by_itself_and_a_run_plays_once(built):
    _, html = built
    assert "autoplay" not in html.lower()
    start = html.index("anim_pendulum_test = new Animation(")
    assert "play_animation" not in html[start:], "the player is started when the page loads"
    assert re.search(r'value="once" id="_anim_radio1__pendulum_test"\s+checked>', html)
    assert not re.search(r'value="(loop|reflect)"[^>]*checked>', html)
    assert 'matchMedia("(prefers-reduced-motion: reduce)")' in html
    assert 'document.forms["_anim_loop_select_pendulum_test"]' in html


def test_every_control_is_labelled_and_nothing_comes_from_the_network(built):
    player, html = built
    assert "http://" not in html and "https://" not in html and "<link" not in html
    buttons = re.findall(r"<button([^>]*)>(.*?)</button>", html, re.S)
    assert len(buttons) == 9
    for attributes, inside in buttons:
        assert re.search(r'aria-label="[A-Z][a-z ]+"', attributes), attributes
        assert '<svg viewBox="0 0 16 16" aria-hidden="true" focusable="false">' in inside
    assert 'aria-label="Frame (1 to 5)"' in html
    # A named form is a landmark (two players on a page would repeat it), and a form may not be a radio group.
    assert re.search(r'<form action="#n" name="_anim_loop_select_pendulum_test" class="anim-state">'
                     r'<div class="anim-state" role="radiogroup" aria-label="Repetition mode">', html)
    assert "</div></form>" in html and html.count("<form") == 1
    frames = animation.frame_data(html)
    image = re.search(r'<img id="_anim_img_pendulum_test" alt="([^"]+)" width="720" height="306" '
                      r'src="data:image/png;base64,([^"]+)">', html)
    assert image and image.group(1) == player.alt and image.group(2) == frames[0]
    still = re.search(r'<img class="book-player-still" alt="[^"]+" width="720" height="306" '
                      r'src="data:image/png;base64,([^"]+)">', html)
    assert still and still.group(1) == frames[3]
    assert "Shown: frame 4 of 5 (t = 0.60 s)" in html


def test_the_player_fits_its_column():
    html = small_pendulum(frames=2)[0].to_html()
    assert re.search(r"\.book-player \.animation img \{[^}]*max-width: 100%", html)
    assert re.search(r"\.book-player input\[type=range\]\.anim-slider \{[^}]*width: 100%", html)
    assert re.search(r"@media print \{[^@]*\.book-player \.animation[^{]*\{ display: none !important; \}", html)


def test_nbval_masks_the_frames_but_not_their_number(built):
    """Like the PNG of a still figure, which nbval does not compare, a frame's pixels are masked; the
    frame count and everything else of the player stay compared."""
    _, html = built
    config = configparser.ConfigParser()
    config.read(BOOK_ROOT / "tests" / "nbval_sanitize.cfg")
    masked = html
    for section in config.sections():
        masked = re.sub(config[section]["regex"], config[section]["replace"], masked)
    assert "base64," not in masked.replace("base64,FRAME", "")
    assert masked.count("data:image/png;base64,FRAME") == 5 + 2
    assert "new Array(5)" in masked


def test_the_caption_holds_no_tex_the_page_would_show_raw():
    sigmas = np.array([0.2, 0.5])
    a = np.linspace(-1, 1, 5)
    player = animation.policy_slider_player(sigmas, a, np.ones((2, 5)), {"s": np.arange(10.0).reshape(2, 5)},
                                            name="spread", caption="c", alt="a")
    assert player.frame_labels == ["σ = 0.2", "σ = 0.5"]
    caption = re.search(r"<figcaption>(.*?)</figcaption>", player.to_html(), re.S).group(1)
    assert "$" not in caption and "\\" not in caption
    assert animation.plain_text(r"$V^{\pi_\theta}_0(s)$") == "Vπθ0(s)"


# ----------------------------------------------------------------------------- frames drawn in layers


def _pendulum():
    return small_pendulum(name="pend", frames=5)[0]


def _backward_recursion():
    walk = lib.gridworld(p=0.2, size=2)
    V, policy = lib.backward_recursion(walk.P, -walk.r, 4, terminal=np.arange(4.0), minimize=True)
    return animation.backward_recursion_player(V, policy, action_names=list(grid.ACTIONS), name="dp", caption="c",
                                               alt="a")


def _gridworld_episodes():
    return animation.gridworld_episodes_player(_episodes(), name="episodes", caption="c", alt="a")


def _policy_slider():
    gauss = lib.GaussianPolicy(2, 1)
    a = np.linspace(-2, 2, 41)
    thetas = [gauss.pack(W=[[-2.0, -0.5]], b=[0.3], log_std=[np.log(sd)]) for sd in (0.2, 0.5, 1.0)]
    density = np.array([np.exp(gauss.log_prob(th, np.zeros((a.size, 2)), a[:, None])) for th in thetas])
    scores = np.array([gauss.grad_log_prob(th, np.zeros((a.size, 2)), a[:, None]) for th in thetas])
    return animation.policy_slider_player(np.array([0.2, 0.5, 1.0]), a, density,
                                          {"mean": scores[:, :, 2], "log spread": scores[:, :, 3]},
                                          name="spread", caption="c", alt="a")


def _estimator_law():
    theta = np.linspace(0.1, 0.9, 4)
    law = (np.column_stack([2 / theta, 1 / (1 - theta)]), np.column_stack([theta, 1 - theta]))
    return animation.estimator_law_player(theta, {"plain": law}, np.full(theta.size, 3.0), name="law", caption="c",
                                          alt="a")


def _reinforce_grid():
    softmax = lib.SoftmaxPolicy(16, 4)
    rng = np.random.default_rng(0)
    thetas = [softmax.init(rng, scale=s) for s in (0.0, 1.0, 3.0)]
    values = np.array([lib.policy_values(lib.gridworld(0.2), softmax, th, 10)[0][0] for th in thetas])
    return animation.reinforce_grid_player([0, 4, 10], np.array([softmax.probs(t) for t in thetas]), values,
                                           np.linspace(0.1, 0.5, 11), optimum=0.55, name="rf", caption="c", alt="a")


PLAYERS = {
    "pendulum": _pendulum,
    "backward recursion": _backward_recursion,
    "gridworld episodes": _gridworld_episodes,
    "policy slider": _policy_slider,
    "estimator law": _estimator_law,
    "reinforce grid": _reinforce_grid,
}


def _full_drawings(player) -> list[bytes]:
    """Every frame's pixels as ``savefig`` draws the whole figure (the reference the layers must match)."""
    import matplotlib

    frames = []
    with matplotlib.rc_context({"savefig.dpi": player.dpi, "savefig.bbox": "standard"}):
        for k in range(player.n_frames):
            player.draw(k)
            frames.append(animation._savefig_rgba(player.figure, player.dpi))
    return frames


def _frames_in_layers(player):
    """Every frame of ``player`` drawn in layers in one pass, as its HTML draws them, and the layers."""
    player.draw(0)
    layers = animation._Layers(player.figure, animation._flat_artists(player.artists), player.dpi)
    layered = []
    for k in range(player.n_frames):
        player.draw(k)
        layered.append(layers.frame())
    return layers, layered


@pytest.mark.parametrize("kind", list(PLAYERS))
def test_each_frame_drawn_in_layers_is_the_whole_figure_drawn_pixel_for_pixel(kind):
    """The layered frames are drawn in one pass as the player's HTML draws them (no full drawing in
    between that could leave its state behind), then compared with full drawings, byte for byte."""
    player = PLAYERS[kind]()
    layers, layered = _frames_in_layers(player)
    assert layers.full_draws == 0, "the layers fell back to full drawings, so this test would check nothing"
    assert any(part for part in layers.background), "nothing was drawn once"
    full = _full_drawings(player)
    for k in range(player.n_frames):
        assert layered[k] == full[k], f"frame {k} differs from the whole figure drawn"
    assert len(set(full)) == player.n_frames, "two frames look alike: the comparison could not tell them apart"


@pytest.mark.parametrize("kind", ["pendulum", "reinforce grid"])
def test_the_players_html_holds_each_frame_of_the_whole_figure_drawn(kind, monkeypatch):
    """Through the player's HTML: every frame is the palette PNG of the full drawing, and the figure was drawn
    whole only once (the background)."""
    player = PLAYERS[kind]()
    drawn = []
    whole = animation._savefig_rgba
    monkeypatch.setattr(animation, "_savefig_rgba", lambda *args: drawn.append(1) or whole(*args))
    frames = animation.frame_data(player.to_html())
    assert len(drawn) == 1
    size = tuple(int(v) for v in player.figure.get_size_inches() * player.dpi)
    assert frames == [animation._palette_png(rgba, size) for rgba in _full_drawings(player)]


def _two_axes_player(draw_more):
    """Two axes side by side; frame k moves a dot in the left one, and ``draw_more(k, parts)`` changes more."""
    from matplotlib.figure import Figure

    figure = Figure(figsize=(4.0, 2.0), layout="constrained")
    left, right = figure.subplots(1, 2)
    (dot,) = left.plot([0.0], [0.0], "o")
    left.set(xlim=(-1, 3), ylim=(-1, 1))
    right.set(xlim=(-1, 3), ylim=(-1, 1))
    note = right.text(0.0, 0.0, "still")
    label = left.text(0.0, 0.5, "", clip_on=False)
    parts = {"note": note, "label": label, "left": left, "right": right}

    def draw(k):
        dot.set_data([k], [0.0])
        draw_more(k, parts)

    return animation.Player("two", figure, draw, 3, {"dot": dot, "label": label}, alt="a", caption="c",
                            frame_labels=["0", "1", "2"])


@pytest.mark.parametrize(
    "change",
    [
        pytest.param(lambda k, p: p["note"].set_text(f"frame {k}"), id="an artist not among the changing ones"),
        pytest.param(lambda k, p: p["right"].set_ylim(-1 - k, 1), id="the limits of an axes"),
        pytest.param(lambda k, p: p["label"].set_text("a long label reaching the right axes " * k),
                     id="a foreground that reaches a later axes"),
        pytest.param(lambda k, p: p["right"].plot([k], [0.0]), id="an artist added"),
    ],
)
def test_a_frame_whose_background_would_not_hold_is_drawn_whole(change):
    player = _two_axes_player(change)
    layers, layered = _frames_in_layers(player)
    assert layers.full_draws >= 1
    assert layered == _full_drawings(_two_axes_player(change))
