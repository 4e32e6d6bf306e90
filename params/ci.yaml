# Tiny profile for the end-to-end test in CI: every notebook, on a twin of 3 people.
description: smallest run that exercises every notebook
seed: 0
convention: corrected
study_dir: null
objects_dir: null
study:
  participants: 3
  sessions_per_giver: 1
  handovers_per_object: 1
  frames_per_phase: {fetching: 1, approach: 2, moment: 2, exchange: 1, after: 2}
  captures_per_object: 2
  test_captures_per_object: 2
  objects_source: modelled
clustering:                  # handoverlib.params.SECTIONS['clustering']
  n_components: 3            # the thesis kept 3 principal components
  k_range: [2, 15]
  n_init: 10
  rule: plurality            # the thesis's exception: objects without a majority take their largest cluster
classification:              # tiny: every code path, not a meaningful accuracy
  copies_per_photo: 2
  folds: 2
  batch_size: 16
  learning_rate: 0.00003
  epochs: 2
  dropout: 0.2
  trainable: [fc8, head]
  impact_steps: [1, 2]
