"""DNN-MRFT's offline pipeline: what makes and measures the shipped models.

The joint cost between processes, the classes and the class tables built from it, the
simulated MRFT tests and the training data, the network's training (``dnnmrft train``),
the evaluation against the non-parametric baseline (``dnnmrft evaluate``) and the model
card. It imports from :mod:`dnnmrft_cli.identification` (what runs at identification
time: features, network, refinement, identify, plan, model files, the class tables'
reader); that package never imports this one.
"""
