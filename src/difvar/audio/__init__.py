"""Sounds: offline corpora, MFCC features, manifests and sound banks for environments."""

from difvar.audio.bank import SoundBank
from difvar.audio.corpora import CORPORA, build_corpus, corpus_dir, ensure_corpus
from difvar.audio.features import (
    AudioError,
    SilentAudio,
    file_mfcc,
    is_silence,
    load_audio,
    mfcc,
)
from difvar.audio.manifest import Clip, read_manifest, write_manifest

__all__ = [
    "CORPORA",
    "AudioError",
    "Clip",
    "SilentAudio",
    "SoundBank",
    "build_corpus",
    "corpus_dir",
    "ensure_corpus",
    "file_mfcc",
    "is_silence",
    "load_audio",
    "mfcc",
    "read_manifest",
    "write_manifest",
]
