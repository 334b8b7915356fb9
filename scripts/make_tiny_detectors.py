"""Build tiny random-weight detectors for offline tests and benchmarks: ``make_tiny_detectors.py OUT_DIR``.

Writes ``OUT_DIR/mask2former`` and ``OUT_DIR/owlv2``, each saved with ``save_pretrained``
together with its processor, loadable by ``detection.backend=mask2former`` / ``owlv2``:

* Mask2Former: a Swin backbone (4 stages of 1 layer, embed 16), 1 pixel-decoder layer, 2
  decoder layers, hidden 32, 10 queries, 64 px input; its labels are 10 COCO names, 7 of
  them ours under COCO's names (couch, potted plant, tv, ...) and 3 unknown to us (person,
  wall-other-merged, banner), so the label table and the dropping of unknown labels run;
* OWLv2: a ViT of 1 layer (hidden 32, 64 px, 16 px patches: 16 boxes per image) and a text
  tower of 1 layer, with a CLIP tokenizer (byte-level BPE, ``</w>`` word ends) trained on the
  spot on our query texts; its special tokens come last, as in CLIP's vocabulary (OWLv2 treats
  a query whose first token id is 0 as padding).

Nothing is downloaded. The detections are nonsense, which is the point: thresholds, empty
detections and unknown labels all get exercised on the real processor / forward /
post-processing path.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

TINY_COCO_LABELS = ("chair", "couch", "potted plant", "bed", "toilet", "tv", "dining table",
                    "person", "wall-other-merged", "banner")
IMAGE_SIZE = 64  # pixels, both models


def build_tiny_mask2former(out_dir: str | Path, seed: int = 0) -> Path:
    """Write the tiny Mask2Former and its image processor to ``out_dir``; returns the folder."""
    import torch
    from transformers import (
        Mask2FormerConfig,
        Mask2FormerForUniversalSegmentation,
        Mask2FormerImageProcessorPil,
        SwinConfig,
    )

    id2label = dict(enumerate(TINY_COCO_LABELS))
    backbone = SwinConfig(
        image_size=IMAGE_SIZE, patch_size=4, embed_dim=16, depths=[1, 1, 1, 1], num_heads=[1, 1, 1, 1],
        window_size=4, out_features=["stage1", "stage2", "stage3", "stage4"],
    )
    config = Mask2FormerConfig(
        backbone_config=backbone, feature_size=32, mask_feature_size=32, hidden_dim=32,
        encoder_feedforward_dim=64, dim_feedforward=64, encoder_layers=1, decoder_layers=2,
        num_attention_heads=2, num_queries=10, common_stride=4,
        id2label=id2label, label2id={v: k for k, v in id2label.items()},
    )
    torch.manual_seed(seed)
    model = Mask2FormerForUniversalSegmentation(config).eval()
    processor = Mask2FormerImageProcessorPil(size={"height": IMAGE_SIZE, "width": IMAGE_SIZE})
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out)
    processor.save_pretrained(out)
    return out


def train_clip_tokenizer(vocab_size: int = 512):
    """A ``CLIPTokenizer`` whose BPE merges are trained on our query texts (specials last)."""
    from tokenizers import Tokenizer, models, pre_tokenizers, trainers
    from transformers import CLIPTokenizer

    from objnav_jax.models.detection_labels import query_texts

    texts, _ = query_texts()
    tok = Tokenizer(models.BPE(end_of_word_suffix="</w>"))
    tok.pre_tokenizer = pre_tokenizers.ByteLevel(add_prefix_space=False)
    trainer = trainers.BpeTrainer(
        vocab_size=vocab_size, end_of_word_suffix="</w>", initial_alphabet=pre_tokenizers.ByteLevel.alphabet()
    )
    tok.train_from_iterator(texts * 4, trainer=trainer)
    raw = json.loads(tok.to_str())["model"]
    vocab = dict(raw["vocab"])
    vocab["<|startoftext|>"] = len(vocab)
    vocab["<|endoftext|>"] = len(vocab)
    merges = [tuple(m) if isinstance(m, list) else tuple(m.split(" ")) for m in raw["merges"]]
    return CLIPTokenizer(vocab=vocab, merges=merges)


def build_tiny_owlv2(out_dir: str | Path, seed: int = 0) -> Path:
    """Write the tiny OWLv2 and its processor (image processor + tokenizer) to ``out_dir``."""
    import torch
    from transformers import Owlv2Config, Owlv2ForObjectDetection, Owlv2ImageProcessorPil, Owlv2Processor

    tokenizer = train_clip_tokenizer()
    tower = {"hidden_size": 32, "intermediate_size": 64, "num_hidden_layers": 1, "num_attention_heads": 2}
    config = Owlv2Config(
        text_config=tower | {
            "vocab_size": len(tokenizer), "max_position_embeddings": 16, "pad_token_id": tokenizer.pad_token_id,
            "bos_token_id": tokenizer.bos_token_id, "eos_token_id": tokenizer.eos_token_id,
        },
        vision_config=tower | {"image_size": IMAGE_SIZE, "patch_size": 16},
        projection_dim=32,
    )
    torch.manual_seed(seed)
    model = Owlv2ForObjectDetection(config).eval()
    processor = Owlv2Processor(
        image_processor=Owlv2ImageProcessorPil(size={"height": IMAGE_SIZE, "width": IMAGE_SIZE}), tokenizer=tokenizer
    )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model.save_pretrained(out)
    processor.save_pretrained(out)
    return out


def build_tiny_detectors(out_dir: str | Path, seed: int = 0) -> dict[str, Path]:
    """Both tiny models under ``out_dir``: {backend name: folder}."""
    out = Path(out_dir)
    return {"mask2former": build_tiny_mask2former(out / "mask2former", seed),
            "owlv2": build_tiny_owlv2(out / "owlv2", seed)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out_dir", help="folder to write mask2former/ and owlv2/ to")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    for name, path in build_tiny_detectors(args.out_dir, args.seed).items():
        print(name, path)


if __name__ == "__main__":
    main()
