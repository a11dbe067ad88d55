"""Typed application keys, in one place."""

from __future__ import annotations

from aiohttp import web

from .config import ServerConfig

CONFIG = web.AppKey("config", ServerConfig)
