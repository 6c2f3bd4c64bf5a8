"""The live page: speak into a browser and watch the face move (``python -m synthesis live``).

- :mod:`.server`: the aiohttp application (page, assets, the face once, the audio WebSocket, stats, file mode)
- :mod:`.session`: per-WebSocket state and the batching of the network across sessions
- :mod:`.face`: the AAM as the page's WebGL draws it
- :mod:`.bench`: ``python -m synthesis bench live``
- ``static/``: the page, its scripts (the capture worklet, the WebGL face) and style

Its own process, never inside the Django site (which stays free of torch). See docs/live.md.
"""
