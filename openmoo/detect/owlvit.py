"""OWL-ViT / OWLv2 through Hugging Face transformers (the paper's detector), for users with weights.

    det = OwlViTDetector("google/owlvit-base-patch32")          # hub id (needs the weights cached) or a local folder
    det = OwlViTDetector("/models/owlv2-base-patch16", variant="owlv2")

A universal score threshold (as in the paper) decides found / not found. Offline and without the
weights, construction fails at once with instructions instead of retrying the hub.
"""

from __future__ import annotations

import numpy as np

from openmoo.detect.base import Detection, DetectorError, ImageQuery, Query, QueryResult, check_image, check_queries

DEFAULT_MODELS = {"owlvit": "google/owlvit-base-patch32", "owlv2": "google/owlv2-base-patch16-ensemble"}


class OwlViTDetector:
    version = "1"

    def __init__(self, model: str | None = None, variant: str = "owlvit", threshold: float = 0.1, bf16: bool | None = None,
                 device: str = "cpu", processor=None, model_obj=None):
        if variant not in DEFAULT_MODELS:
            raise DetectorError(f"unknown OWL variant {variant!r}; valid: {', '.join(DEFAULT_MODELS)}")
        self.name = variant
        from openmoo.hardware import fast_bf16

        # bf16 autocast where it is native (the CPU's bf16 instructions, or a GPU), else fp32
        self.threshold, self.device = threshold, device
        self.bf16 = (device != "cpu" or fast_bf16()) if bf16 is None else bf16
        import torch

        self._torch = torch
        if model_obj is not None and processor is not None:  # given directly (tests, custom builds)
            self.model, self.processor = model_obj.eval().to(device), processor
            return
        from transformers import Owlv2ForObjectDetection, Owlv2Processor, OwlViTForObjectDetection, OwlViTProcessor

        model = model or DEFAULT_MODELS[variant]
        proc_cls, model_cls = (OwlViTProcessor, OwlViTForObjectDetection) if variant == "owlvit" else (Owlv2Processor, Owlv2ForObjectDetection)
        try:
            self.processor = proc_cls.from_pretrained(model)
            self.model = model_cls.from_pretrained(model).eval().to(device)
        except (OSError, ValueError) as e:
            raise DetectorError(
                f"{variant} weights {model!r} are not available here ({type(e).__name__}). openmoo never downloads at run "
                f"time: on a machine with internet run `huggingface-cli download {DEFAULT_MODELS[variant]}` and copy the "
                f"Hugging Face cache here (then --detector {variant} finds them), or `--local-dir DIR` and pass the folder "
                f"(`moo detect --weights DIR`, make_detector({variant!r}, model=DIR)); or use the embedded detector (--detector miniowl)."
            ) from None

    def _autocast(self):
        return self._torch.autocast(self.device, dtype=self._torch.bfloat16, enabled=self.bf16)

    def detect(self, image: np.ndarray, queries: list[Query], top_k: int = 5) -> list[QueryResult]:
        image, queries = check_image(image), check_queries(queries)
        h, w = image.shape[:2]
        results = [QueryResult(i) for i in range(len(queries))]
        text_idx = [i for i, q in enumerate(queries) if isinstance(q, str)]
        torch = self._torch
        if text_idx:
            texts = [queries[i] for i in text_idx]
            inputs = self.processor(text=[texts], images=[image], return_tensors="pt", padding="max_length", truncation=True).to(self.device)
            with torch.no_grad(), self._autocast():
                out = self.model(**inputs)
            out.logits, out.pred_boxes = out.logits.float(), out.pred_boxes.float()
            post = self.processor.post_process_grounded_object_detection(out, threshold=self.threshold, target_sizes=[(h, w)], text_labels=[texts])[0]
            for box, score, label in zip(post["boxes"].tolist(), post["scores"].tolist(), post["labels"].tolist()):
                results[text_idx[label]].detections.append(Detection(_clip(box, w, h), float(score)))
        for i, q in enumerate(queries):
            if isinstance(q, ImageQuery):
                inputs = self.processor(images=[image], query_images=[q.image], return_tensors="pt").to(self.device)
                with torch.no_grad(), self._autocast():
                    out = self.model.image_guided_detection(**inputs)
                out.logits, out.target_pred_boxes = out.logits.float(), out.target_pred_boxes.float()
                post = self.processor.post_process_image_guided_detection(out, threshold=self.threshold, nms_threshold=0.3,
                                                                          target_sizes=torch.tensor([[h, w]]))[0]
                for box, score in zip(post["boxes"].tolist(), post["scores"].tolist()):
                    results[i].detections.append(Detection(_clip(box, w, h), float(score)))
        for r in results:
            r.detections = sorted(r.detections, key=lambda d: -d.score)[:top_k]
        return results


def _clip(box, w, h) -> tuple[float, float, float, float]:
    x0, y0, x1, y1 = box
    return (float(np.clip(x0, 0, w)), float(np.clip(y0, 0, h)), float(np.clip(x1, 0, w)), float(np.clip(y1, 0, h)))
