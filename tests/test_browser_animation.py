"""The moving figures of the built book (:mod:`lib.animation`) in a real browser.

For every player the chapters show, headless Chromium (no network but 127.0.0.1) opens its page
of the strict build and checks what a reader does with it: the player's script ran (its
``Animation`` object exists, with as many frames as the page holds); pressing play with the
keyboard moves the shown frame on; moving the slider to a chosen frame with the arrow keys shows
exactly that frame's image; axe, run over the whole page, finds nothing in a player; at a phone's
width (390 px) nothing scrolls sideways; for a reader who prefers reduced motion the repeating
modes are off; in print the controls are hidden and the still frame shows. One page is also
opened from disk (``file://``), with no server at all. The axe report and the phone's width
are read from the one visit of the page that the tests of the whole book judge too
(:func:`book_visit.visit`).
"""

from __future__ import annotations

import re
import time

import pytest
from book_visit import visit
from browser_utils import DESKTOP, PHONE, chromium, open_page, serve

from lib.animation import frame_data

pytestmark = pytest.mark.browser

#: Every player of the book: its name and the page that shows it.
PLAYERS = {
    "pendulum_euler": "chapters/01_pendulum.html",
    "pendulum_noise": "chapters/01_pendulum.html",
    "dp_backward": "chapters/02_stochastic_control.html",
    "grid_episodes": "chapters/03_mdp_gridworld.html",
    "gaussian_spread": "chapters/04_policies.html",
    "two_action_law": "chapters/05_policy_gradient.html",
    "reinforce_grid": "chapters/06_reinforce.html",
    "pendulum_balance": "chapters/06_reinforce.html",
}


@pytest.fixture(scope="module")
def book_url(built_book):
    with serve(built_book.html) as url:
        yield url


@pytest.fixture(scope="module")
def driver():
    browser = chromium(DESKTOP)
    yield browser
    browser.quit()


def _player_frames(html_file, name: str) -> list[str]:
    """The frames of player ``name`` as the page's HTML holds them."""
    text = html_file.read_text(encoding="utf8")
    start = text.index(f'id="player-{name}"')
    end = text.index("</figure>", start)
    return frame_data(text[start:end])


def _state(driver, name: str) -> dict:
    return driver.execute_script(
        """
        const name = arguments[0];
        const anim = window['anim_' + name];
        const img = document.getElementById('_anim_img_' + name);
        const figure = document.getElementById('player-' + name);
        if (!anim || !img || !figure) return {loaded: false, figure: !!figure};
        return {loaded: true, frames: anim.frames.length, current: anim.current_frame,
                src: img.getAttribute('src'), declared: Number(figure.dataset.frames),
                slider: Number(document.getElementById('_anim_slider_' + name).value)};
        """,
        name,
    )


def _open(driver, url: str, name: str) -> dict:
    open_page(driver, url)
    started = time.monotonic()
    state = _state(driver, name)
    while not state["loaded"] and time.monotonic() - started < 5:
        time.sleep(0.05)
        state = _state(driver, name)
    if not state["loaded"]:
        assert state["figure"], f"{url} has no player {name}"
        pytest.fail(f"the player's script did not load: window.anim_{name} is missing on {url}")
    return state


def _control(driver, name: str, label: str):
    from selenium.webdriver.common.by import By

    return driver.find_element(By.CSS_SELECTOR, f'#player-{name} [aria-label="{label}"]')


def test_every_player_is_on_its_page(built_book):
    found = {}
    for page in sorted(set(PLAYERS.values())):
        text = (built_book.html / page).read_text(encoding="utf8")
        for name in re.findall(r'<figure class="book-player" id="player-([a-z0-9_]+)"', text):
            assert name not in found, f"player {name} appears twice"
            found[name] = page
    assert found == PLAYERS


@pytest.mark.parametrize("name", sorted(PLAYERS))
def test_play_moves_the_frame_and_the_slider_shows_the_chosen_frame(driver, book_url, built_book, name):
    from selenium.webdriver.common.keys import Keys

    page = PLAYERS[name]
    frames = _player_frames(built_book.html / page, name)
    state = _open(driver, book_url + page, name)
    assert state["frames"] == state["declared"] == len(frames) >= 2
    assert state["current"] == 0 and state["src"] == f"data:image/png;base64,{frames[0]}"

    play = _control(driver, name, "Play")
    driver.execute_script("arguments[0].scrollIntoView({block: 'center'})", play)
    assert driver.execute_script("return arguments[0].tabIndex", play) >= 0
    play.send_keys(Keys.ENTER)  # keyboard, as a reader without a mouse presses it
    started = time.monotonic()
    while _state(driver, name)["current"] == 0 and time.monotonic() - started < 10:
        time.sleep(0.05)
    _control(driver, name, "Pause").send_keys(Keys.ENTER)
    moved = _state(driver, name)
    assert moved["current"] > 0, "pressing play did not move the frame"
    assert moved["src"] == f"data:image/png;base64,{frames[moved['current']]}"

    chosen = len(frames) // 2 + 1 if len(frames) > 2 else 1
    slider = driver.find_element("id", f"_anim_slider_{name}")
    slider.send_keys(Keys.HOME)
    assert _state(driver, name)["current"] == 0
    slider.send_keys(*[Keys.ARROW_RIGHT] * chosen)
    shown = _state(driver, name)
    assert shown["current"] == shown["slider"] == chosen
    assert shown["src"] == f"data:image/png;base64,{frames[chosen]}"
    slider.send_keys(Keys.END)
    assert _state(driver, name)["current"] == len(frames) - 1


@pytest.mark.parametrize("page", sorted(set(PLAYERS.values())))
def test_axe_finds_nothing_in_the_players_of_a_page(driver, book_url, built_book, page):
    """axe over the whole page (rules such as landmark-unique compare a player with the rest of
    its page) finds no violation whose elements lie in a player."""
    report = visit(driver, book_url, built_book.html, page).axe
    assert "error" not in report, report
    assert [v for v in report["violations"] if v["playerTargets"]] == []


@pytest.mark.parametrize("name", sorted(PLAYERS))
def test_nothing_scrolls_sideways_at_phone_width(driver, book_url, built_book, name):
    """Narrowed from the desktop's width to a phone's, the player fits the window and its column."""
    report = visit(driver, book_url, built_book.html, PLAYERS[name])
    assert name not in report.players_not_loaded, f"the player's script did not load: window.anim_{name} is missing"
    assert name in report.players, f"{PLAYERS[name]} has no player {name}"
    widths = report.players[name]
    assert widths["window"] == PHONE[0]
    assert widths["page"] <= widths["window"], widths
    assert widths["right"] <= widths["column"] + 0.5, widths
    assert 0 < widths["image"] <= widths["window"], widths


def test_reduced_motion_turns_the_repeating_modes_off(driver, book_url):
    name = "pendulum_euler"
    driver.execute_cdp_cmd(
        "Emulation.setEmulatedMedia", {"features": [{"name": "prefers-reduced-motion", "value": "reduce"}]}
    )
    try:
        _open(driver, book_url + PLAYERS[name], name)
        modes = driver.execute_script(
            """
            const form = document.forms['_anim_loop_select_' + arguments[0]];
            return [...form.elements].map((e) => [e.value, e.checked, e.disabled]);
            """,
            name,
        )
        flagged = driver.execute_script(
            "return document.getElementById('player-' + arguments[0]).dataset.reducedMotion", name
        )
    finally:
        driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"features": []})
    assert modes == [["once", True, False], ["loop", False, True], ["reflect", False, True]]
    assert flagged == "true"
    _open(driver, book_url + PLAYERS[name], name)
    assert driver.execute_script(
        "return [...document.forms['_anim_loop_select_' + arguments[0]].elements].every((e) => !e.disabled)", name
    ), "the repeating modes are off for a reader who did not ask for reduced motion"


def test_in_print_the_controls_are_hidden_and_the_still_frame_shows(driver, book_url, built_book):
    name = "dp_backward"
    frames = _player_frames(built_book.html / PLAYERS[name], name)
    _open(driver, book_url + PLAYERS[name], name)
    driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": "print"})
    try:
        shown = driver.execute_script(
            """
            const figure = document.getElementById('player-' + arguments[0]);
            const visible = (e) => e.getClientRects().length > 0 && getComputedStyle(e).display !== 'none';
            const still = figure.querySelector('img.book-player-still');
            return {controls: [...figure.querySelectorAll('button, input, form')].filter(visible).length,
                    player: visible(figure.querySelector('.animation')), still: visible(still),
                    src: still.getAttribute('src'), caption: figure.querySelector('figcaption').innerText};
            """,
            name,
        )
    finally:
        driver.execute_cdp_cmd("Emulation.setEmulatedMedia", {"media": ""})
    assert shown["controls"] == 0 and not shown["player"] and shown["still"]
    assert shown["src"] == f"data:image/png;base64,{frames[-1]}"
    assert f"the online book plays all {len(frames)} frames" in shown["caption"]
    assert "Press play" not in shown["caption"]


def test_a_player_works_from_disk_without_a_server(driver, built_book):
    name = "grid_episodes"
    page = built_book.html / PLAYERS[name]
    state = _open(driver, page.as_uri(), name)
    assert state["frames"] == len(_player_frames(page, name))
    driver.execute_script("window['anim_' + arguments[0]].last_frame()", name)
    assert _state(driver, name)["current"] == state["frames"] - 1
