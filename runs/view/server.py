"""The page's server: the page, its script, the scene, and states over a WebSocket (aiohttp).

Read-only by construction: no endpoint changes a run. The page asks for
one state at a time and asks again once it has drawn it, so a slow page
gets fewer states, never a queue (a live run far faster than the page is
sampled; the newest state is the one sent). Messages on the WebSocket are
JSON:

- page -> server: ``{"want": "state", "t_s": 12.5}`` (``t_s`` for a replay:
  the state at that time; live: the newest state after the last one sent),
  ``{"want": "robot", "robot": 3, "t_s": 12.5}`` (details for hover);
- server -> page: ``{"kind": "state", ...}`` (``runs.view.scene``'s state),
  ``{"kind": "robot", ...}``, ``{"kind": "end", "status": ..., "t_s": ...}``
  (a live run ended).
"""

from __future__ import annotations

import asyncio
import json
import threading
import weakref
from pathlib import Path
from typing import Any

from aiohttp import WSMsgType, web

STATIC = Path(__file__).with_name("static")
LIVE_WAIT_S = 0.5
"""How often a live state request that waits for a newer state looks whether its page went away."""


def make_app(source: Any, live: bool) -> web.Application:
    """``source``: a ``Replay`` or a ``LiveSource``."""

    async def index(request: web.Request) -> web.FileResponse:
        return web.FileResponse(STATIC / "index.html")

    async def scene(request: web.Request) -> web.Response:
        current = await asyncio.to_thread(source.current_scene) if live else source.scene
        return web.json_response({**current, "live": live})

    async def socket(request: web.Request) -> web.WebSocketResponse:
        ws = web.WebSocketResponse(heartbeat=30, max_msg_size=1 << 16)
        await ws.prepare(request)
        sockets.add(ws)
        version = 0
        async for msg in ws:
            if msg.type != WSMsgType.TEXT:
                continue
            try:
                ask = json.loads(msg.data)
                want = ask["want"]
                t_s = float(ask.get("t_s", 0.0))
            except (ValueError, KeyError, TypeError):
                continue  # a malformed request is ignored: the page asks again
            if want == "state" and live:
                newest, state, ended = version, None, None
                while not ws.closed:  # until there is a newer state or the run ended: the page waits for one
                    newest, state, ended = await asyncio.to_thread(source.newer_than, version, LIVE_WAIT_S)
                    if newest > version or ended is not None:
                        break
                if newest > version and state is not None:
                    await ws.send_str(json.dumps({"kind": "state", **state}))
                version = newest
                if ended is not None:
                    await ws.send_str(json.dumps({"kind": "end", **ended}))
            elif want == "state":
                await ws.send_str(json.dumps({"kind": "state", **source.state_at(t_s)}))
            elif want == "robot" and isinstance(ask.get("robot"), int):
                details = source.robot_details(ask["robot"]) if live else source.robot_details(ask["robot"], t_s)
                await ws.send_str(json.dumps({"kind": "robot", **details}))
        return ws

    sockets: weakref.WeakSet[web.WebSocketResponse] = weakref.WeakSet()

    async def close_sockets(app: web.Application) -> None:  # open pages would hold the shutdown back
        for ws in list(sockets):
            await ws.close(message=b"server closed")

    app = web.Application()
    app.on_shutdown.append(close_sockets)
    app.add_routes([web.get("/", index), web.get("/scene", scene), web.get("/ws", socket),
                    web.static("/static", STATIC)])
    return app


class ViewServer:
    """The server on its own thread and event loop (beside an emulator, or alone for ``testbed view``)."""

    def __init__(self, source: Any, live: bool, host: str = "127.0.0.1", port: int = 0) -> None:
        self.source, self.live, self.host = source, live, host
        self._loop = asyncio.new_event_loop()
        self._ready = threading.Event()
        self._runner: web.AppRunner | None = None
        self.port = port
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._serve, daemon=True, name="view-server")
        self._thread.start()
        self._ready.wait()
        if self.error is not None:
            raise self.error

    def _serve(self) -> None:
        asyncio.set_event_loop(self._loop)
        try:
            self._runner = web.AppRunner(make_app(self.source, self.live), access_log=None)
            self._loop.run_until_complete(self._runner.setup())
            site = web.TCPSite(self._runner, self.host, self.port)
            self._loop.run_until_complete(site.start())
            self.port = self._runner.addresses[0][1]
        except BaseException as e:  # e.g. the port is taken: reported to the caller
            self.error = e
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/"

    def close(self) -> None:
        if self._runner is not None and self.error is None:
            asyncio.run_coroutine_threadsafe(self._runner.cleanup(), self._loop).result(timeout=10)
        self._loop.call_soon_threadsafe(self._loop.stop)
        self._thread.join(timeout=10)
