"""Tiny random-weight models with the real architectures and file layouts, built locally (no
download): the tests and ``bench/gpu_check.py --tiny`` load them through the same code as real
weights. Their outputs are noise-like, so they check plumbing, shapes and the blending maths, not
image quality.
"""

from __future__ import annotations

import json
from pathlib import Path

from .weights import offline_imports

TEXT_TOKENS = 40  # tokenizer model_max_length of the tiny text encoders


def _byte_symbols() -> list[str]:
    """The 256 printable stand-ins byte-level BPE uses for bytes (GPT-2's scheme): printable bytes
    are themselves, the rest are shifted past 255 in order."""
    printable = set(range(33, 127)) | set(range(161, 173)) | set(range(174, 256))
    out, extra = [], 0
    for b in range(256):
        if b in printable:
            out.append(chr(b))
        else:
            out.append(chr(256 + extra))
            extra += 1
    return out


def tiny_tokenizer():
    """A CLIP tokenizer whose vocabulary is the 256 byte symbols (plus end-of-word forms) and no
    merges: every character is one token."""
    offline_imports()
    from transformers import CLIPTokenizer

    vocab: dict[str, int] = {}
    for s in _byte_symbols():
        vocab[s] = len(vocab)
    for s in _byte_symbols():
        vocab[s + "</w>"] = len(vocab)
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    return CLIPTokenizer(vocab=vocab, merges=[], model_max_length=TEXT_TOKENS)


def _text_config(tokens: int, hidden: int = 32):
    from transformers import CLIPTextConfig

    return CLIPTextConfig(vocab_size=tokens, hidden_size=hidden, intermediate_size=37, num_attention_heads=4,
                          num_hidden_layers=2, max_position_embeddings=TEXT_TOKENS, projection_dim=hidden,
                          bos_token_id=tokens - 2, eos_token_id=tokens - 1, pad_token_id=tokens - 1)


def _vae():
    from diffusers import AutoencoderKL

    # four blocks: the 8x down-sampling of the real SD / SDXL VAEs
    return AutoencoderKL(block_out_channels=(8, 16, 16, 16), in_channels=3, out_channels=3,
                         down_block_types=["DownEncoderBlock2D"] * 4, up_block_types=["UpDecoderBlock2D"] * 4,
                         latent_channels=4, norm_num_groups=8, sample_size=64)


def _scheduler():
    from diffusers import DDIMScheduler

    return DDIMScheduler(beta_start=0.00085, beta_end=0.012, beta_schedule="scaled_linear", timestep_spacing="leading",
                         steps_offset=1, clip_sample=False, set_alpha_to_one=False)


def build_tiny_sdxl(folder: Path, seed: int = 0) -> Path:
    """An SDXL-architecture pipeline (two text encoders, text_time conditioning) saved to ``folder``."""
    offline_imports()
    import torch
    from diffusers import StableDiffusionXLImg2ImgPipeline, UNet2DConditionModel
    from transformers import CLIPTextModel, CLIPTextModelWithProjection

    torch.manual_seed(seed)
    tok = tiny_tokenizer()
    cfg = _text_config(len(tok))
    unet = UNet2DConditionModel(
        block_out_channels=(16, 32), layers_per_block=1, sample_size=8, in_channels=4, out_channels=4,
        down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"), up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"),
        attention_head_dim=(2, 4), use_linear_projection=True, addition_embed_type="text_time",
        addition_time_embed_dim=8, transformer_layers_per_block=(1, 1),
        projection_class_embeddings_input_dim=cfg.projection_dim + 6 * 8, cross_attention_dim=2 * cfg.hidden_size,
        norm_num_groups=8)
    pipe = StableDiffusionXLImg2ImgPipeline(vae=_vae(), text_encoder=CLIPTextModel(cfg), text_encoder_2=CLIPTextModelWithProjection(cfg),
                                            tokenizer=tok, tokenizer_2=tok, unet=unet, scheduler=_scheduler())
    pipe.save_pretrained(folder)
    return Path(folder)


def build_tiny_inpaint(folder: Path, seed: int = 1, in_channels: int = 9) -> Path:
    """An SD-inpainting-architecture pipeline (UNet fed latents + mask + masked-image latents when
    ``in_channels`` is 9; a plain 4-channel UNet otherwise) saved to ``folder``."""
    offline_imports()
    import torch
    from diffusers import StableDiffusionInpaintPipeline, UNet2DConditionModel
    from transformers import CLIPTextModel

    torch.manual_seed(seed)
    tok = tiny_tokenizer()
    cfg = _text_config(len(tok))
    unet = UNet2DConditionModel(
        block_out_channels=(16, 32), layers_per_block=1, sample_size=8, in_channels=in_channels, out_channels=4,
        down_block_types=("DownBlock2D", "CrossAttnDownBlock2D"), up_block_types=("CrossAttnUpBlock2D", "UpBlock2D"),
        attention_head_dim=(2, 4), cross_attention_dim=cfg.hidden_size, norm_num_groups=8)
    pipe = StableDiffusionInpaintPipeline(vae=_vae(), text_encoder=CLIPTextModel(cfg), tokenizer=tok, unet=unet,
                                          scheduler=_scheduler(), safety_checker=None, feature_extractor=None,
                                          requires_safety_checker=False)
    pipe.save_pretrained(folder)
    return Path(folder)


def build_tiny_stage1(folder: Path) -> dict[str, str]:
    """The three Stage I models (anchor SDXL, perspective inpainter, ERP outpainter) under ``folder``;
    -> the config fields pointing at them."""
    folder = Path(folder)
    return {"anchor_model": str(build_tiny_sdxl(folder / "anchor")),
            "inpaint_model": str(build_tiny_inpaint(folder / "inpaint", seed=1)),
            "erp_model": str(build_tiny_inpaint(folder / "erp", seed=2))}


def build_tiny_dpt(folder: Path, seed: int = 3, size: int = 32) -> Path:
    """A DPT depth model (ViT backbone, reassemble + fusion neck, depth head) with its preprocessor config."""
    offline_imports()
    import torch
    from transformers import DPTConfig, DPTForDepthEstimation

    torch.manual_seed(seed)
    cfg = DPTConfig(image_size=size, patch_size=8, hidden_size=32, num_hidden_layers=4, backbone_out_indices=[0, 1, 2, 3],
                    num_attention_heads=4, intermediate_size=37, neck_hidden_sizes=[8, 16, 16, 32], fusion_hidden_size=16,
                    reassemble_factors=[4, 2, 1, 0.5], head_in_index=-1)
    DPTForDepthEstimation(cfg).save_pretrained(folder)
    (Path(folder) / "preprocessor_config.json").write_text(json.dumps(
        {"size": {"height": size, "width": size}, "image_mean": [0.5, 0.5, 0.5], "image_std": [0.5, 0.5, 0.5]}) + "\n")
    return Path(folder)


TINY_PANOPTIC_CLASSES = ("wall", "floor", "sofa", "lamp", "sky")


def build_tiny_mask2former(folder: Path, seed: int = 4) -> Path:
    """A Mask2Former (Swin backbone, multi-scale deformable pixel decoder, masked-attention decoder)
    over TINY_PANOPTIC_CLASSES."""
    offline_imports()
    import torch
    from transformers import Mask2FormerConfig, Mask2FormerForUniversalSegmentation, SwinConfig

    torch.manual_seed(seed)
    swin = SwinConfig(image_size=64, patch_size=4, embed_dim=16, depths=[1, 1, 1, 1], num_heads=[1, 1, 2, 2], window_size=4,
                      out_features=["stage1", "stage2", "stage3", "stage4"])
    labels = dict(enumerate(TINY_PANOPTIC_CLASSES))
    cfg = Mask2FormerConfig(backbone_config=swin, feature_size=32, mask_feature_size=32, hidden_dim=32, num_queries=6,
                            num_labels=len(labels), encoder_layers=1, decoder_layers=2, encoder_feedforward_dim=32,
                            dim_feedforward=32, num_attention_heads=2, common_stride=4, id2label=labels,
                            label2id={v: k for k, v in labels.items()})
    Mask2FormerForUniversalSegmentation(cfg).save_pretrained(folder)
    return Path(folder)
