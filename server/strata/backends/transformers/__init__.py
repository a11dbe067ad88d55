"""transformers (PyTorch) models behind the ONNX backends' interfaces: monocular depth (DPT /
Depth-Anything) and panoptic segmentation (Mask2Former / OneFormer), from local weights only."""
