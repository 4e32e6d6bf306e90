# Thesis scale: about 3,300 handover moments (Fig 4.5 counts ~230 per object); for a big machine.
extends: default
description: the twin at the thesis's scale and hyper-parameters
study:
  sessions_per_giver: 2
  frames_per_phase: {fetching: 2, approach: 3, moment: 10, exchange: 2, after: 3}
  captures_per_object: 40
  test_captures_per_object: 20
classification:              # the thesis's settings
  learner: alexnet           # the thesis's network (default.yaml's learner is the descriptor model)
  jpeg_quality: [95, 95]     # its prepared images: cv2.imwrite's JPEG
  copies_per_photo: 93       # augmented images per photograph
  folds: 5
  batch_size: 128
  learning_rate: 0.0001
  epochs: 20
  dropout: 0.5
  trainable: [fc6, fc7, fc8, head]
  weights: null              # a bvlc_alexnet.npy (or torch state dict) to fine-tune, as the thesis did
  device: auto               # CUDA when present
  impact_steps: [1, 2, 3, 4, 5]
