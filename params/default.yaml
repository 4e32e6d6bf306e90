# The default profile: what `make figures` regenerates on a laptop.
# Keys are documented in handoverlib/params.py (SCHEMA); unknown keys are an error.
description: default report on a 2-core laptop
seed: 0
objects_dir: null          # null: the thesis's published reference objects (../shared/thesis-data/objects)
convention: corrected      # corrected (the thesis's text) or thesis-code (its author's code)
