"""HTTP adapter (aiohttp): only translates requests to the pipeline and bundle."""
