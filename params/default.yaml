# The default profile: what `make figures` regenerates on a 2-core laptop, on the synthetic twin.
# Keys are documented in handoverlib/params.py (SCHEMA); unknown keys are an error.
description: the digital twin of the thesis study, laptop-sized
seed: 0
convention: corrected        # corrected (the thesis's text) or thesis-code (its author's code)
study_dir: null              # null: data/synthetic/default, generated when missing or when `study` changes
objects_dir: null            # null: the study's objects
study:                       # the twin's knobs (handoverlib/synth/study.py, SynthConfig)
  participants: 11
  sessions_per_giver: 1
  handovers_per_object: 1
  frames_per_phase: {fetching: 2, approach: 3, moment: 4, exchange: 2, after: 3}
  captures_per_object: 8
  test_captures_per_object: 8
  objects_source: modelled   # or real: the thesis's reference photographs for the 15 objects
clustering:                  # handoverlib.params.SECTIONS['clustering']
  n_components: 3            # the thesis kept 3 principal components
  k_range: [2, 15]
  n_init: 10
  rule: plurality            # the thesis's exception: objects without a majority take their largest cluster
