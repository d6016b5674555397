"""Object detection for masks. Backends take an image and queries, never the simulator."""

from openmoo.detect.oracle import boxes_from_segmentation

__all__ = ["boxes_from_segmentation"]
