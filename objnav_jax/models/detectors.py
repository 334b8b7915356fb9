"""Detector backends through transformers (``detection.mode=model``), from a local folder or
the local hub cache (``local_files_only``: nothing is downloaded here).

* ``mask2former``: a closed-set COCO segmentation model (``AutoModelForUniversalSegmentation``,
  e.g. ``facebook/mask2former-swin-large-coco-panoptic`` or ``-coco-instance``), the paper's kind
  (Detic gives instance masks of COCO classes); its instance post-processing gives one mask per
  detection, so no depth is needed.
* ``owlv2``: an open-vocabulary detector (``AutoModelForZeroShotObjectDetection``, e.g.
  ``google/owlv2-base-patch16-ensemble``) asked for our categories by name
  (``detection_labels.query_texts``); its boxes become masks through the depth inside each box
  (``box_masks.boxes_to_labels``).

Both take a batch of frames in one forward pass: ``detect(frames)`` with ``frames`` a list of
(rgb u8 [H, W, 3], depth f32 [H, W] m or None) -> list of category ids i32 [H, W] (0: none).
Detections scoring at or below ``threshold`` are dropped, and so are those whose label is none
of ours (counted). ``counts`` holds frames, detections kept and unknown labels dropped.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from objnav_jax.errors import UserError
from objnav_jax.extras import require
from objnav_jax.models.box_masks import boxes_to_labels, masks_to_labels
from objnav_jax.models.detection_labels import label_lookup, query_texts

__all__ = ["Mask2FormerDetector", "Owlv2Detector", "make_detector"]

Frame = tuple[np.ndarray, "np.ndarray | None"]  # rgb u8 [H, W, 3], depth f32 [H, W] (m) or None


class _TransformersDetector:
    """Loading, device and dtype shared by the backends; subclasses set the auto classes."""

    needs_depth = False
    _processor_class = "AutoImageProcessor"
    _model_class = ""

    def __init__(self, model: str, threshold: float = 0.5, device: str = "cpu", dtype: str = "float32"):
        require("models", "torch", "transformers", purpose="detection.mode=model")
        import torch
        import transformers

        self.model_key = f"transformers:{model}"
        self.threshold = float(threshold)
        self.device = torch.device(device)
        self.dtype = getattr(torch, dtype)
        self.counts: Counter[str] = Counter(frames=0, detections=0, unknown_labels=0)
        if (Path(model).is_absolute() or model.startswith((".", "~"))) and not Path(model).expanduser().is_dir():
            raise UserError(f"detection.model={model}: folder not found")
        try:
            self.processor = getattr(transformers, self._processor_class).from_pretrained(model, local_files_only=True)
            self.model = getattr(transformers, self._model_class).from_pretrained(
                model, dtype=self.dtype, local_files_only=True
            )
        except (OSError, ValueError) as err:
            raise UserError(
                f"detection.model={model}: cannot load it offline as detection.backend="
                f"{self.backend} ({str(err).strip().splitlines()[0].split('. ')[0][:200]}); give a local folder or run "
                "`huggingface-cli download` first"
            ) from None
        self.model.to(self.device).eval()

    def _to_device(self, inputs: Any) -> dict:
        import torch

        return {
            k: (v.to(self.device, self.dtype) if torch.is_floating_point(v) else v.to(self.device))
            for k, v in inputs.items()
        }

    def _count(self, labels: np.ndarray) -> None:
        self.counts["detections"] += int((labels > 0).sum())
        self.counts["unknown_labels"] += int((labels <= 0).sum())


class Mask2FormerDetector(_TransformersDetector):
    """Closed-set instance masks (Mask2Former and other ``AutoModelForUniversalSegmentation``
    models with instance post-processing); labels through ``detection_labels.label_lookup``."""

    backend = "mask2former"
    _model_class = "AutoModelForUniversalSegmentation"

    def __init__(self, model: str, threshold: float = 0.5, device: str = "cpu", dtype: str = "float32"):
        super().__init__(model, threshold, device, dtype)
        self.lookup = label_lookup(self.model.config.id2label)

    def detect(self, frames: Sequence[Frame]) -> list[np.ndarray]:
        import torch

        rgbs = [np.asarray(f[0], np.uint8) for f in frames]
        sizes = [im.shape[:2] for im in rgbs]
        inputs = self._to_device(self.processor(images=rgbs, return_tensors="pt"))
        with torch.inference_mode():
            out = self.model(**inputs)
        out.class_queries_logits = out.class_queries_logits.float()
        out.masks_queries_logits = out.masks_queries_logits.float()
        results = self.processor.post_process_instance_segmentation(
            out, threshold=self.threshold, target_sizes=sizes, return_binary_maps=True
        )
        labelled = []
        for size, res in zip(sizes, results):
            self.counts["frames"] += 1
            segments = res["segments_info"]
            keep = [i for i, seg in enumerate(segments) if seg["score"] > self.threshold]
            if not keep:
                labelled.append(np.zeros(size, np.int32))
                continue
            masks = res["segmentation"].cpu().numpy()[keep] > 0.5  # [K, H, W] binary maps
            labels = self.lookup[np.array([segments[i]["label_id"] for i in keep])]
            scores = np.array([segments[i]["score"] for i in keep], np.float32)
            self._count(labels)
            labelled.append(masks_to_labels(masks, scores, labels, size))
        return labelled


class Owlv2Detector(_TransformersDetector):
    """Open-vocabulary boxes (OWLv2, OWL-ViT) for our categories' text queries; masks through the
    depth inside each box (``box_masks``): needs the depth of every frame."""

    backend = "owlv2"
    needs_depth = True
    _processor_class = "AutoProcessor"
    _model_class = "AutoModelForZeroShotObjectDetection"

    def __init__(
        self,
        model: str,
        threshold: float = 0.5,
        device: str = "cpu",
        dtype: str = "float32",
        percentile: float = 25.0,
        band_m: float = 0.5,
    ):
        super().__init__(model, threshold, device, dtype)
        self.percentile, self.band_m = float(percentile), float(band_m)
        texts, self.query_ids = query_texts()
        length = self.model.config.text_config.max_position_embeddings  # OWL pads queries to it (16)
        self.text_inputs = self.processor.tokenizer(  # tokenized once: [Q, L]
            texts, padding="max_length", truncation=True, max_length=length, return_tensors="pt"
        )

    def detect(self, frames: Sequence[Frame]) -> list[np.ndarray]:
        import torch

        if any(f[1] is None for f in frames):
            raise ValueError("detection.backend=owlv2 needs the depth of every frame")
        rgbs = [np.asarray(f[0], np.uint8) for f in frames]
        pixels = self.processor.image_processor(images=rgbs, return_tensors="pt")
        n = len(rgbs)
        inputs = self._to_device({
            "input_ids": self.text_inputs["input_ids"].repeat(n, 1),  # [n * Q, L]: Q queries per image
            "attention_mask": self.text_inputs["attention_mask"].repeat(n, 1),
            "pixel_values": pixels["pixel_values"],
        })
        with torch.inference_mode():
            out = self.model(**inputs)
        out.logits, out.pred_boxes = out.logits.float(), out.pred_boxes.float()
        # OWLv2 pads each image to a square at the bottom / right: boxes are relative to that square
        squares = [(max(im.shape[:2]),) * 2 for im in rgbs]
        results = self.processor.post_process_grounded_object_detection(
            out, threshold=self.threshold, target_sizes=squares
        )
        labelled = []
        for (rgb, depth), res in zip(frames, results):
            self.counts["frames"] += 1
            labels = self.query_ids[res["labels"].cpu().numpy()]
            self._count(labels)
            labelled.append(boxes_to_labels(
                res["boxes"].cpu().numpy(), res["scores"].cpu().numpy(), labels,
                np.asarray(depth, np.float32), self.percentile, self.band_m,
            ))
        return labelled


def make_detector(det_cfg: Any) -> Mask2FormerDetector | Owlv2Detector:
    """The backend of ``objnav_jax.config.DetectionConfig`` (``detection.mode=model``)."""
    d = det_cfg
    if d.backend == "owlv2":
        return Owlv2Detector(d.model, d.threshold, d.device, d.dtype, d.box_depth_percentile, d.box_depth_band_m)
    return Mask2FormerDetector(d.model, d.threshold, d.device, d.dtype)
