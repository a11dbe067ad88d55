"""Where weights come from: a local folder, or a repo id inside a local Hugging Face cache folder.

Never the network: the hub's offline switches are set before diffusers / transformers are first
imported (``offline_imports``) and every ``from_pretrained`` gets ``local_files_only=True``. A weight
location that is not there is a ``ModelError`` naming the config field and the path looked at.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..onnx.session import ModelError

OFFLINE_ENV = {"HF_HUB_OFFLINE": "1", "TRANSFORMERS_OFFLINE": "1", "DIFFUSERS_OFFLINE": "1",
               "HF_DATASETS_OFFLINE": "1", "HF_HUB_DISABLE_TELEMETRY": "1", "DISABLE_TELEMETRY": "1"}


def offline_imports() -> None:
    """Switch the Hugging Face libraries to offline mode (call before importing them; idempotent).
    huggingface_hub reads its switches when first imported, so an earlier import is corrected too."""
    os.environ.update(OFFLINE_ENV)
    import huggingface_hub.constants as hub_constants

    hub_constants.HF_HUB_OFFLINE = True
    hub_constants.HF_HUB_DISABLE_TELEMETRY = True
    from diffusers.utils import logging as diffusers_logging
    from transformers.utils import logging as transformers_logging

    diffusers_logging.set_verbosity_error()
    diffusers_logging.disable_progress_bar()
    transformers_logging.set_verbosity_error()
    transformers_logging.disable_progress_bar()


def resolve(location: str, field: str, cache_dir: str = "", marker: str = "model_index.json") -> tuple[str, str | None]:
    """-> (what to pass to from_pretrained, cache_dir or None). ``location`` is a folder holding
    ``marker`` (a pipeline's model_index.json, a model's config.json), or a repo id ("org/name")
    present in the local cache ``cache_dir`` (the hub layout: models--org--name/snapshots/<rev>/)."""
    if not location:
        raise ModelError(field, "not set (give a local folder of diffusers / transformers weights; nothing is downloaded)")
    path = Path(location).expanduser()
    if path.is_dir():
        if not (path / marker).is_file():
            raise ModelError(field, f"'{path}' has no {marker} (expected a saved diffusers / transformers folder)")
        return str(path), None
    if cache_dir and location.count("/") == 1 and not location.startswith(("/", ".", "~")):
        cached = Path(cache_dir).expanduser() / ("models--" + location.replace("/", "--"))
        snapshots = sorted((cached / "snapshots").glob("*/" + marker))
        if not snapshots:
            raise ModelError(field, f"'{location}' is not in the local cache '{cached}' (no snapshots/*/{marker}); "
                                    "put the weights there or point the field at a folder")
        return location, str(Path(cache_dir).expanduser())
    raise ModelError(field, f"weights not found: '{path}' is not a folder"
                            + ("" if cache_dir else " (or name a repo id and set the cache folder)"))


def present(location: str, cache_dir: str = "", marker: str = "model_index.json") -> str | None:
    """None if the weights are there, else the message saying what is missing (for GET /api/backends)."""
    try:
        resolve(location, "weights", cache_dir, marker)
        return None
    except ModelError as exc:
        return str(exc).removeprefix("weights: ")


def torch_device(device: str, field: str):
    """"auto" -> CUDA when there is one, else CPU; a named device that is absent is an error."""
    import torch

    if device == "auto":
        device = "cuda" if torch.cuda.is_available() else "cpu"
    if device.startswith("cuda") and not torch.cuda.is_available():
        raise ModelError(field, f"'{device}' asked for, but this machine has no CUDA device")
    if device not in ("cpu",) and not device.startswith("cuda"):
        raise ModelError(field, f"'{device}' must be 'auto', 'cpu' or 'cuda[:N]'")
    return torch.device(device)


def load_pipeline(cls_name: str, location: str, field: str, cache_dir: str, device, **kwargs):
    """A diffusers pipeline class (by name) from local weights, on ``device`` (fp16 on CUDA, fp32 on CPU)."""
    offline_imports()
    import diffusers
    import torch

    source, cache = resolve(location, field, cache_dir)
    dtype = torch.float16 if device.type == "cuda" else torch.float32
    cls = getattr(diffusers, cls_name)
    try:
        pipe = cls.from_pretrained(source, cache_dir=cache, local_files_only=True, dtype=dtype, **kwargs)
    except (OSError, ValueError, KeyError) as exc:  # a folder with missing or mismatched component files
        raise ModelError(field, f"'{location}' could not be loaded as {cls_name}: {exc}") from exc
    pipe.set_progress_bar_config(disable=True)
    return pipe.to(device)
