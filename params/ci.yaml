# Tiny profile for the end-to-end test in CI: every notebook, on a twin of 3 people.
extends: default
description: smallest run that exercises every notebook
study:
  participants: 3
  frames_per_phase: {fetching: 1, approach: 2, moment: 2, exchange: 1, after: 2}
  captures_per_object: 2
  test_captures_per_object: 2
classification:              # tiny: every code path, not a meaningful accuracy
  copies_per_photo: 2
  folds: 2
  batch_size: 16
  epochs: 2
  compact_epochs: 2
  trainable: [fc8, head]
  impact_steps: [1, 2]
  methods: [alexnet, descriptors]   # the compact CNN and the linear probe are tested on their own (tests/test_compact.py, tests/test_descriptor_model.py)
