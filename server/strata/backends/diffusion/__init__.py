"""Diffusion backends (diffusers), loaded from local weights only: LayerPano3D's Stage I panorama
(anchor views, perspective inpainting, polar outpainting with circular blending) and diffusion
inpainting for layer completion. Nothing here imports diffusers at module import time."""
