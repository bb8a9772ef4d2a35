"""``difvar serve`` in a real headless Chromium (Debian's, driven by Playwright) with a fake mic.

A person's session end to end: record pairs on the Teach page (the microphone plays a wordset
clip), see them counted, delete one, run a tiny fine-tuning job to the end on the Fine-tune
page (and see it after a reload), then give a command on the Try page and watch the robot.

Set ``DIFVAR_SCREENSHOTS=DIR`` to save a screenshot of each page there (the README's come
from ``DIFVAR_SCREENSHOTS=docs``).
"""

from __future__ import annotations

import os
import shutil
import time
from pathlib import Path

import numpy as np
import pytest
import soundfile as sf
from serve_helpers import CHECKPOINT, TINY_JOB, corpus_clip, running_server

CHROMIUM = Path("/usr/bin/chromium")
LAUNCH_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-fake-device-for-media-stream",
    "--use-fake-ui-for-media-stream",
]
HOLD_S = 1.3  # how long the test holds the record button
MIC_PAUSE_S = 2.0  # silence after the word in the fake microphone's clip (longer than HOLD_S)
VIEWPORT = {"width": 1180, "height": 860}
WORDS = ("zero", "one", "two", "three")  # the wordset words of Row's four blocks, in order

playwright = pytest.importorskip("playwright.sync_api", reason="playwright is not installed")
if not CHROMIUM.is_file():
    pytest.skip("no /usr/bin/chromium (make setup installs it)", allow_module_level=True)


def clear_command(wordset: Path, word: str) -> Path:
    """The unseen-speaker clip of ``word`` that the checkpoint's Dif-VAR reads most surely as
    its intent at every loudness (Chromium's fake microphone plays it about twice as loud)."""
    from difvar.audio.features import mfcc
    from difvar.serve.robot import Robot

    robot = Robot(CHECKPOINT)
    intent = WORDS.index(word)
    best, best_margin = None, -1.0
    for k in range(50):
        try:
            clip = corpus_clip(wordset, word, k=k)
        except IndexError:
            break
        y, _ = sf.read(clip, dtype="float32")
        goals = [robot.goal(mfcc(np.clip(y * g, -1, 1))) for g in (0.5, 1.0, 2.0, 4.0)]
        margin = min(s if i == intent else -1.0 for _, i, s in goals)
        if margin > best_margin:
            best, best_margin = clip, margin
    assert best is not None and best_margin > 0, "no clip of the test wordset reads as the word"
    return best


def fake_mic_clip(clip: Path, out: Path) -> Path:
    """The clip then silence, as 16-bit wav. Chromium plays it from the start each time the
    page opens the microphone (once per press), then loops."""
    y, sr = sf.read(clip, dtype="float32")
    y = np.concatenate([y, np.zeros(int(MIC_PAUSE_S * sr), np.float32)])
    sf.write(out, y, sr, subtype="PCM_16")
    return out


def hold(page, selector: str, seconds: float = HOLD_S) -> None:
    box = page.locator(selector).bounding_box()
    page.mouse.move(box["x"] + box["width"] / 2, box["y"] + box["height"] / 2)
    page.mouse.down()
    time.sleep(seconds)
    page.mouse.up()


def shot(page, name: str) -> None:
    folder = os.environ.get("DIFVAR_SCREENSHOTS")
    if folder:
        Path(folder).mkdir(parents=True, exist_ok=True)
        page.screenshot(path=str(Path(folder) / f"serve-{name}.png"), full_page=True)


def test_teach_finetune_try_in_a_browser(wordset: Path, tmp_path: Path) -> None:
    clip = fake_mic_clip(clear_command(wordset, "two"), tmp_path / "mic.wav")
    pairs = tmp_path / "pairs"
    with (
        running_server(pairs, tmp_path / "state") as (base, _),
        playwright.sync_playwright() as pw,
    ):
        browser = pw.chromium.launch(
            executable_path=str(CHROMIUM),
            headless=True,
            args=[*LAUNCH_FLAGS, f"--use-file-for-fake-audio-capture={clip}"],
        )
        try:
            page = browser.new_page(viewport=VIEWPORT)
            page.set_default_timeout(120_000)  # a loaded machine answers slowly
            errors: list[str] = []
            page.on("pageerror", lambda e: errors.append(str(e)))

            # ---- Teach: two spoken pairs from different views, one "nothing here".
            page.goto(base + "/teach")
            page.wait_for_selector("body[data-ready='1']")
            for move in ("3", "4"):
                page.click(f"#pad button[data-action='{move}']")
                hold(page, "#record")
                page.wait_for_function(
                    "document.getElementById('msg').textContent.match(/^(saved|not saved)/)"
                )
                assert page.inner_text("#msg").startswith("saved"), page.inner_text("#msg")
            page.click("#nothing")
            page.wait_for_function("document.querySelectorAll('#pairs .pair').length === 3")
            assert "3 in all, 1 of nothing" in page.inner_text("#pairs-summary")
            assert page.locator("#pairs .pair audio").count() == 2
            assert len(list(pairs.glob("pair-*.png"))) == 3
            assert len(list(pairs.glob("pair-*.wav"))) == 3
            shot(page, "teach")
            page.locator("#pairs .pair .del").first.click()
            page.wait_for_function("document.querySelectorAll('#pairs .pair').length === 2")
            assert len(list(pairs.glob("pair-*.png"))) == 2
            # The counter asks the server again after the list is redrawn: wait for its answer.
            page.wait_for_function(
                "document.getElementById('pair-count').textContent.includes('2 pairs taught')"
            )

            # ---- Fine-tune: a tiny job to the end, live; still there after a reload.
            page.goto(base + "/finetune")
            page.wait_for_selector("body[data-ready='1']")
            assert page.inner_text("#npairs") == "2"
            page.click("summary")
            page.select_option("#fwhat", "voice")  # a new voice: nothing to practise
            assert page.is_disabled("#rl_steps") and page.is_disabled("#fdomain")
            page.select_option("#fwhat", "place")
            assert page.is_enabled("#rl_steps")
            for field in ("rl_steps", "rep_epochs", "old_pairs", "n_envs", "eval_episodes"):
                page.fill(f"#{field}", str(TINY_JOB[field]))
            page.click("#start")
            page.wait_for_selector(".job[data-status='running']", timeout=120_000)
            page.wait_for_selector(".job[data-status='done']", timeout=600_000)
            result = page.inner_text(".job .result")
            assert "before" in result and "after" in result and "%" in result, result
            shot(page, "finetune")
            page.reload()
            page.wait_for_selector(".job[data-status='done'] .use")
            page.click(".job .use")
            page.wait_for_selector(".job .msg.good")

            # ---- Try: the fine-tuned robot follows a spoken command in the simulator.
            page.goto(base + "/try")
            page.wait_for_selector("body[data-ready='1']")
            assert page.locator("#run option").count() == 2
            assert page.locator("#run").input_value().startswith("job-")
            page.select_option("#wanted", "2")
            hold(page, "#record")
            page.wait_for_selector("#result[data-done='1']", timeout=300_000)
            assert "It stopped" in page.inner_text("#result")
            assert page.inner_text("#step") == "· step 20"  # every frame of the episode came
            assert page.inner_text("#heard") == "The robot understood: “third block”"
            shot(page, "try")
            assert not errors, errors
        finally:
            browser.close()
    shutil.rmtree(pairs, ignore_errors=True)
