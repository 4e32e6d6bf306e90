# Tiny profile for the end-to-end test in CI.
description: smallest run that exercises every notebook
seed: 0
objects_dir: null
convention: corrected
