"""Watching a run in a browser: ``testbed view`` serves a page that draws a live run or replays a recorded one.

- ``scene``: what stands still (the arena, targets, fixed radio nodes) and a world's state at one instant,
  as the JSON the page draws; the one format for both sources.
- ``replay``: a run's state at any time, read back from a results folder (trajectories, message log).
- ``live_source``: the newest state of a live run, from its zenoh keys (``tb/S/world``, ``tb/S/scene``,
  ``tb/S/events`` and the observations), like any other client of ``docs/protocol.md``.
- ``server``: the page, its script and a WebSocket on aiohttp, loopback by default and read-only.
"""
