"""The paper's experiments as runnable definitions (``difvar experiment ...``)."""
