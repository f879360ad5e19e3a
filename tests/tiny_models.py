"""Tiny random diffusers components built in code and saved with ``save_pretrained`` (the way diffusers tests pipelines)."""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

import torch

# The appearance model's target declaration: albedo, and roughness / metallicity stacked in one image.
APPEARANCE = {
    "target_names": ["albedo", "material"],
    "albedo": {"prediction_space": "srgb", "up_to_scale": False},
    "material": {"prediction_space": "stack", "sub_target_names": ["roughness", "metallicity", None]},
    "roughness": {"prediction_space": "linear", "up_to_scale": False},
    "metallicity": {"prediction_space": "linear", "up_to_scale": False},
}


def save_letter_tokenizer(folder: Path) -> None:
    """A CLIP BPE tokenizer over single letters (no merges), saved to ``folder``."""
    from transformers import CLIPTokenizer

    vocab = {"<|startoftext|>": 0, "!": 1, "<|endoftext|>": 2}
    letters = [chr(c) for c in range(ord("a"), ord("z") + 1)]
    for tok in letters + [c + "</w>" for c in letters]:
        vocab[tok] = len(vocab)
    with tempfile.TemporaryDirectory() as src:
        (Path(src) / "vocab.json").write_text(json.dumps(vocab))
        (Path(src) / "merges.txt").write_text("#version: 0.2\n")
        CLIPTokenizer(str(Path(src) / "vocab.json"), str(Path(src) / "merges.txt"), model_max_length=77).save_pretrained(str(folder))


def save_tiny_marigold(folder: Path, target_properties: dict = APPEARANCE) -> Path:
    """Write a MarigoldIntrinsicsPipeline of random tiny components to ``folder``; returns ``folder``."""
    from diffusers import AutoencoderKL, DDIMScheduler, MarigoldIntrinsicsPipeline, UNet2DConditionModel
    from transformers import CLIPTextConfig, CLIPTextModel, CLIPTokenizer

    n_targets = len(target_properties["target_names"])
    torch.manual_seed(0)
    unet = UNet2DConditionModel(
        block_out_channels=(16, 32), layers_per_block=1, sample_size=16, in_channels=4 * (1 + n_targets),
        out_channels=4 * n_targets, down_block_types=("CrossAttnDownBlock2D", "DownBlock2D"),
        up_block_types=("UpBlock2D", "CrossAttnUpBlock2D"), cross_attention_dim=32, attention_head_dim=4, norm_num_groups=8)
    torch.manual_seed(1)
    vae = AutoencoderKL(block_out_channels=[8, 16], in_channels=3, out_channels=3, latent_channels=4, norm_num_groups=4,
                        down_block_types=["DownEncoderBlock2D"] * 2, up_block_types=["UpDecoderBlock2D"] * 2)
    torch.manual_seed(2)
    text = CLIPTextModel(CLIPTextConfig(bos_token_id=0, eos_token_id=2, pad_token_id=2, hidden_size=32, intermediate_size=37,
                                        num_attention_heads=4, num_hidden_layers=2, vocab_size=64))
    scheduler = DDIMScheduler(prediction_type="v_prediction", timestep_spacing="trailing", clip_sample=False)
    # The pipeline only encodes the empty prompt: any CLIP tokenizer will do.
    with tempfile.TemporaryDirectory() as tok:
        save_letter_tokenizer(Path(tok))
        tokenizer = CLIPTokenizer.from_pretrained(tok)
    pipe = MarigoldIntrinsicsPipeline(unet, vae, scheduler, text, tokenizer, prediction_type="intrinsics",
                                      target_properties=target_properties, default_denoising_steps=2,
                                      default_processing_resolution=32)
    pipe.save_pretrained(str(folder))
    return folder
