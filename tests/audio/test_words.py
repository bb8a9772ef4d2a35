"""Word features of the hybrid front end: hashed words and trigrams of the ASR transcript."""

from __future__ import annotations

import numpy as np

from difvar.audio.words import text_tokens, with_words, word_vector


def test_tokens_are_words_and_their_trigrams() -> None:
    assert text_tokens("Lamp ON") == ["w:lamp", "c: la", "c:lam", "c:amp", "c:mp ", "w:on",
                                      "c: on", "c:on "]  # fmt: skip
    assert text_tokens("") == [] and text_tokens("  ...  ") == []


def test_word_vectors_are_unit_and_a_misheard_word_stays_close() -> None:
    v = word_vector("turn on the light", 256)
    assert v.shape == (256,) and v.dtype == np.float32
    assert abs(float(np.linalg.norm(v)) - 1.0) < 1e-6
    np.testing.assert_array_equal(v, word_vector("turn on the light", 256))  # deterministic
    assert not word_vector("", 256).any()
    heard, other = word_vector("light on", 256), word_vector("music off", 256)
    misheard = word_vector("like on", 256)
    assert float(heard @ misheard) > 0.5 > float(heard @ other)


def test_words_ride_in_every_frame_and_silence_stays_zero() -> None:
    mfcc = np.ones((2, 5, 3), np.float32)
    mfcc[1] = 0.0  # the "no sound" input
    words = np.stack([word_vector("lamp on", 8), word_vector("lamp on", 8)])
    x = with_words(mfcc, words)
    assert x.shape == (2, 5, 11) and x.dtype == np.float32
    np.testing.assert_array_equal(x[0, :, :3], 1.0)
    for t in range(5):
        np.testing.assert_array_equal(x[0, t, 3:], words[0])
    assert not x[1].any()
    assert with_words(mfcc[0], words[0]).shape == (5, 11)  # one clip
