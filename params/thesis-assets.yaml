# The thesis's published assets: the real reference objects, the 27 Kinect shots, the 14 prepared
# test images (../shared/thesis-data, or data/thesis-assets after `make thesis-assets`).
# The handover recordings were never published: the twin renders them with the real reference
# objects (objects_source: real), and the network learns the thesis's published classes (Table 4.2).
# Caution when reading its accuracy: the published shots are the ones the reference images were cut
# from (tools top-down on a dark cutting mat, containers from the side in front of a wall), not the
# thesis's training photographs (top-down on white paper, like the test images; never published).
# Trained on them, a network can separate the classes by the setting of the shot alone.
description: the real published assets, with the thesis's class assignment where the recordings are missing
seed: 0
convention: corrected
assets_dir: thesis-data      # thesis-data: $HANDOVER_THESIS_DATA, ../shared/thesis-data or data/thesis-assets
objects_dir: null            # null: the assets' objects
study:                       # the twin standing in for the recordings
  participants: 5
  sessions_per_giver: 1
  handovers_per_object: 1
  frames_per_phase: {fetching: 1, approach: 2, moment: 4, exchange: 1, after: 2}
  captures_per_object: 2
  test_captures_per_object: 2
  objects_source: real
clustering:
  n_components: 3
  k_range: [2, 15]
  n_init: 10
  rule: plurality
classification:
  classes: thesis            # Table 4.2: one (A) = the thin tools and the brush, three (B) = the containers
  prepared_test: thesis-data/test-images-sample
  copies_per_photo: 16       # 25 real shots: more copies each than on the twin
  folds: 3
  batch_size: 32
  learning_rate: 0.00003
  epochs: 8
  dropout: 0.2
  trainable: [fc7, fc8, head]
  weights: null              # a local bvlc_alexnet.npy to fine-tune as the thesis did
  balance: class_and_object
  leakage_free: true
  leave_one_object_out: false
  impact_steps: [1, 3, 5]
