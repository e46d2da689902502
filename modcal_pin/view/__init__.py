"""The meshcat view of a calibration: the scene (:mod:`.scene`, with :mod:`.geometry` and
:mod:`.framing`), drawn as a self-contained HTML file, a live server or a PNG by headless Chromium
(:mod:`.html`, :mod:`.server`, :mod:`.png` with :mod:`.chromium`, :mod:`.processes`)."""
