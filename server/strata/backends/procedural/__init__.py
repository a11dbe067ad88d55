"""The offline panorama backend: a prompt becomes a 3D scene of analytic primitives, ray-cast to images.

Its exact scene is also the ground truth the accuracy harness scores against
(never an input to later stages outside an explicit oracle ablation).
"""
