# Thesis scale: about 3,300 handover moments (Fig 4.5 counts ~230 per object); for a big machine.
description: the twin at the thesis's scale and hyper-parameters
seed: 0
convention: corrected
study_dir: null
objects_dir: null
study:
  participants: 11
  sessions_per_giver: 2
  handovers_per_object: 1
  frames_per_phase: {fetching: 2, approach: 3, moment: 10, exchange: 2, after: 3}
  captures_per_object: 40
  test_captures_per_object: 20
  objects_source: modelled
clustering:                  # handoverlib.params.SECTIONS['clustering']
  n_components: 3            # the thesis kept 3 principal components
  k_range: [2, 15]
  n_init: 10
  rule: plurality            # the thesis's exception: objects without a majority take their largest cluster
classification:              # handoverlib.params.SECTIONS['classification']; the thesis's settings
  classes: clustering        # or thesis: the published assignment (Table 4.2)
  copies_per_photo: 93       # augmented images per photograph
  folds: 5
  batch_size: 128
  learning_rate: 0.0001
  epochs: 20
  dropout: 0.5
  trainable: [fc6, fc7, fc8, head]
  weights: null              # a bvlc_alexnet.npy (or torch state dict) to fine-tune, as the thesis did
  balance: class_and_object
  leakage_free: true
  device: auto               # CUDA when present
  autocast: auto
  impact_steps: [1, 2, 3, 4, 5]
