# The default profile: what `make figures` regenerates on a 2-core laptop, on the synthetic twin.
# Every key is documented in params/README.md (generated from the schema); unknown keys are an error.
# Other profiles say `extends: default` and list only what differs.
description: the digital twin of the thesis study, laptop-sized
seed: 0
convention: corrected        # corrected (the thesis's text) or thesis-code (its author's code)
study_dir: null              # null: data/synthetic/default, generated when missing or when `study` changes
objects_dir: null            # null: the study's objects
study:                       # the twin's knobs (SynthConfig in handoverlib/synth/study.py)
  participants: 11
  sessions_per_giver: 1
  handovers_per_object: 1
  frames_per_phase: {fetching: 2, approach: 3, moment: 4, exchange: 2, after: 3}
  captures_per_object: 8
  test_captures_per_object: 8
  objects_source: modelled   # or real: the thesis's reference photographs for the 15 objects
clustering:                  # ClusteringConfig in handoverlib/clustering/settings.py
  n_components: 3            # the thesis kept 3 principal components
  k_range: [2, 15]
  n_init: 10
  rule: plurality            # the thesis's exception: objects without a majority take their largest cluster
classification:              # ClassificationConfig (+ classes, prepared_test); sized for 2 cores (< 8 min)
  learner: descriptors       # the winner on the twin's validation folds (methods table: compact CNN, AlexNet, linear probe)
  compact_epochs: 15
  compact_learning_rate: 0.003
  descriptor_epochs: 80
  descriptor_learning_rate: 0.01
  descriptor_weight_decay: 0.001   # the kernel head's L2 penalty (chosen on the twin: docs/research-log.md)
  classes: clustering        # the labels the network learns: our clustering (or thesis: Table 4.2)
  copies_per_photo: 4        # augmented images per photograph (thesis: ~93)
  jpeg_quality: [70, 95]     # JPEG round trip of every prepared image (thesis: its files, quality 95)
  folds: 3                   # thesis: 5
  batch_size: 32             # thesis: 128
  learning_rate: 0.00003     # AlexNet's; thesis: 1e-4 (fine-tuning pretrained weights; here from scratch)
  epochs: 8                  # thesis: 20
  dropout: 0.2               # thesis: 0.5, too strong on random conv features
  trainable: [fc7, fc8, head]  # thesis: fc6 too; from scratch the conv layers are frozen random features
  weights: null              # a local bvlc_alexnet.npy to fine-tune as the thesis did
  balance: class_and_object
  leakage_free: true
  impact_steps: [1, 3, 5]    # numbers of object pairs (thesis: 1-5)
