"""Strata: prompt or panorama -> layered, editable 3D Gaussian scene."""

__version__ = "0.1.0"
