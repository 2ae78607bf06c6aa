"""Learned crack segmentation: a small U-Net trained by anomap itself (``anomap train cracks``),
exported to ONNX and run with ONNX Runtime (:mod:`anomap.detect.learned.segmenter`).

Training needs PyTorch (the ``train`` extra); inference needs only ONNX Runtime.
"""
