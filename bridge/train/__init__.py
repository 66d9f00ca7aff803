"""Training of the labeling networks (needs the optional 'train' extra: torch, onnx).

Never imported at run time: the bridge only loads the exported ONNX files.
"""
