"""Typed application keys, in one place."""

from __future__ import annotations

import asyncio

from aiohttp import web

from .config import ServerConfig
from .jobs import JobRunner
from .store import Store

CONFIG = web.AppKey("config", ServerConfig)
STORE = web.AppKey("store", Store)
RUNNER = web.AppKey("runner", JobRunner)
EDIT_LOCKS = web.AppKey("edit_locks", dict[str, asyncio.Lock])
