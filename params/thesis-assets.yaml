# The thesis's published assets: the real reference objects, the 27 Kinect shots, the 14 prepared
# test images (../shared/thesis-data, or data/thesis-assets after `make thesis-assets`).
# The handover recordings were never published: the twin renders them with the real reference
# objects (objects_source: real), and the network learns the thesis's published classes (Table 4.2).
# Caution when reading its accuracy: the published shots are the ones the reference images were cut
# from (tools top-down on a dark cutting mat, containers from the side in front of a wall), not the
# thesis's training photographs (top-down on white paper, like the test images; never published).
# Trained on them, a network can separate the classes by the setting of the shot alone.
extends: default
description: the real published assets, with the thesis's class assignment where the recordings are missing
assets_dir: thesis-data      # thesis-data: $HANDOVER_THESIS_DATA, ../shared/thesis-data or data/thesis-assets
study:                       # the twin standing in for the recordings
  participants: 5
  frames_per_phase: {fetching: 1, approach: 2, moment: 4, exchange: 1, after: 2}
  captures_per_object: 2
  test_captures_per_object: 2
  objects_source: real
classification:
  classes: thesis            # Table 4.2: one (A) = the thin tools and the brush, three (B) = the containers
  prepared_test: thesis-data/test-images-sample
  copies_per_photo: 16       # 25 real shots: more copies each than on the twin
  leave_one_object_out: false
