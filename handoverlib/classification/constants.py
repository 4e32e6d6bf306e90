"""What the classification stage's modules share: the network's layer names, its input and the
pretrained weights' image mean. A leaf (no PyTorch), so that settings and shape measures read them
without loading a network.
"""

CONV_LAYERS = ("conv1", "conv2", "conv3", "conv4", "conv5")
FC_LAYERS = ("fc6", "fc7", "fc8")
LAYERS = CONV_LAYERS + FC_LAYERS + ("head",)
"""The addressable layer names, input to output."""

THESIS_TRAINABLE = ("fc6", "fc7", "fc8", "head")
"""The layers the thesis fine-tuned (reference-results.yaml: "fc6, fc7, fc8 and the new layer trained")."""

INPUT_SIZE = 227
"""Side of the square input image in pixels."""


BVLC_MEAN_BGR = (104.00698793, 116.66876762, 122.67891434)
"""Per-channel mean of caffe's ``ilsvrc_2012_mean.binaryproto`` in B, G, R order (0..255).

The ``bvlc_alexnet`` weights expect BGR input in 0..255 minus this mean. The RG-D images keep the
positions: channel 0 (depth, in place of blue) minus 104.0, channel 1 (green) minus 116.7,
channel 2 (red) minus 122.7. The thesis author's code subtracted no mean; pass ``mean=None``
for that."""

FEATURES = 256 * 6 * 6
"""Length of the flattened pool5 output fed to fc6."""
