"""The transformers VLM backend: any ``AutoModelForImageTextToText`` model with its processor
(LLaVA-1.5 ``llava-hf/llava-1.5-7b-hf``, LLaVA-NeXT, Qwen2-VL, ...), from a local folder or the
local hub cache (``local_files_only``: nothing is downloaded here).

A batch of requests becomes one left-padded ``generate`` call; each request is one user turn
with its images as several image entries of the processor's chat template (several
``<image>`` tokens), or tiled side by side into one image with ``tile_images`` for models that
take one image per turn. Non-square images are padded to a square at the bottom or right
(LLaVA-1.5's "pad" aspect mode; the pixel origin stays at the top left) so that a processor
that center-crops, as LLaVA-1.5's does, keeps the whole map. Decoding is greedy, so runs repeat.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from objnav_jax.errors import UserError
from objnav_jax.extras import require
from objnav_jax.models.base import VlmRequest

__all__ = ["TransformersVlm", "pad_to_square", "tile_horizontally"]


def pad_to_square(image: np.ndarray, fill: tuple[int, int, int] = (255, 255, 255)) -> np.ndarray:
    """uint8 [H, W, 3] -> uint8 [S, S, 3], S = max(H, W): the image at the top left on ``fill``."""
    h, w = image.shape[:2]
    if h == w:
        return image
    s = max(h, w)
    out = np.empty((s, s, 3), np.uint8)
    out[:] = fill
    out[:h, :w] = image
    return out


def tile_horizontally(images: Sequence[np.ndarray], gap: int = 4) -> np.ndarray:
    """uint8 [H, W, 3] images side by side on white, top-aligned: uint8 [max H, sum W + gaps, 3]."""
    h = max(im.shape[0] for im in images)
    w = sum(im.shape[1] for im in images) + gap * (len(images) - 1)
    out = np.full((h, w, 3), 255, np.uint8)
    x = 0
    for im in images:
        out[: im.shape[0], x : x + im.shape[1]] = im
        x += im.shape[1] + gap
    return out


class TransformersVlm:
    """``generate(requests) -> list[str]``: one reply per :class:`VlmRequest`, in order.

    Args:
      model: local folder or hub id (must be in the local cache), e.g. llava-hf/llava-1.5-7b-hf.
      dtype: "float32", "float16" or "bfloat16"; device: a torch device string ("cpu", "cuda:0").
      max_new_tokens: reply length bound; tile_images: one tiled image per request;
      pad_square: pad non-square images to squares (filled with the processor's mean colour).
    """

    def __init__(
        self,
        model: str,
        dtype: str = "float32",
        device: str = "cpu",
        max_new_tokens: int = 64,
        tile_images: bool = False,
        pad_square: bool = True,
    ):
        require("models", "torch", "transformers", purpose="vlm.backend=transformers")
        import torch
        from transformers import AutoModelForImageTextToText, AutoProcessor

        self.model_key = f"transformers:{model}"
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.max_new_tokens = max_new_tokens
        self.tile_images = tile_images
        self.pad_square = pad_square
        try:
            self.processor = AutoProcessor.from_pretrained(model, local_files_only=True)
            self.model = AutoModelForImageTextToText.from_pretrained(
                model, dtype=self.dtype, local_files_only=True
            )
        except OSError as err:
            raise UserError(
                f"vlm.model={model}: cannot load it offline ({str(err).splitlines()[0]}); "
                "give a local folder or run `huggingface-cli download` first"
            ) from None
        self.model.to(self.device).eval()
        tokenizer = self.processor.tokenizer
        tokenizer.padding_side = "left"
        if tokenizer.pad_token is None:
            tokenizer.pad_token = tokenizer.eos_token
        self.pad_token_id = tokenizer.pad_token_id
        mean = getattr(getattr(self.processor, "image_processor", None), "image_mean", None)
        self.pad_fill = tuple(round(255 * x) for x in mean[:3]) if mean is not None else (255, 255, 255)

    @classmethod
    def from_config(cls, vlm_cfg: Any) -> TransformersVlm:
        """From ``objnav_jax.config.VlmConfig``."""
        return cls(vlm_cfg.model, vlm_cfg.dtype, vlm_cfg.device, vlm_cfg.max_new_tokens)

    def _prompt_and_images(self, request: VlmRequest) -> tuple[str, list[Any]]:
        from PIL import Image

        images = list(request.images)
        if self.tile_images and len(images) > 1:
            images = [tile_horizontally(images)]
        if self.pad_square:
            images = [pad_to_square(np.asarray(im, np.uint8), self.pad_fill) for im in images]
        content = [{"type": "image"} for _ in images] + [{"type": "text", "text": request.text}]
        text = self.processor.apply_chat_template(
            [{"role": "user", "content": content}], add_generation_prompt=True, tokenize=False
        )
        return text, [Image.fromarray(np.ascontiguousarray(im, np.uint8)) for im in images]

    def generate(self, requests: Sequence[VlmRequest]) -> list[str]:
        import torch

        texts, images = [], []
        for request in requests:
            text, ims = self._prompt_and_images(request)
            texts.append(text)
            images += ims
        inputs = self.processor(text=texts, images=images or None, padding=True, return_tensors="pt")
        inputs = {
            k: (v.to(self.device, self.dtype) if torch.is_floating_point(v) else v.to(self.device))
            for k, v in inputs.items()
        }
        with torch.inference_mode():
            out = self.model.generate(
                **inputs,
                max_new_tokens=self.max_new_tokens,
                do_sample=False,
                num_beams=1,
                pad_token_id=self.pad_token_id,
            )
        new_tokens = out[:, inputs["input_ids"].shape[1] :]
        return [s.strip() for s in self.processor.batch_decode(new_tokens, skip_special_tokens=True)]
