"""Typed application keys, in one place."""

from __future__ import annotations

import asyncio

from aiohttp import web

from .config import ServerConfig
from .jobs import JobRunner
from .scene_events import SceneEvents
from .store import Store

CONFIG = web.AppKey("config", ServerConfig)
STORE = web.AppKey("store", Store)
RUNNER = web.AppKey("runner", JobRunner)
EDIT_LOCKS = web.AppKey("edit_locks", dict[str, asyncio.Lock])
SCENE_EVENTS = web.AppKey("scene_events", SceneEvents)
