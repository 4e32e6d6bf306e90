"""Write params/README.md: the prose below and the key tables generated from the profile schema
(``handoverlib.workflow.profiles.ProfileConfig``). ``make params-doc`` runs it; a test checks
that the committed README holds the tables the schema gives."""
from pathlib import Path

from handoverlib.workflow.profiles import schema_markdown

INTRO = """# Profiles

A profile is a YAML file of parameters; `make figures PROFILE=<name>` (or
`handover figures --profile <name>`) validates it, generates the synthetic study it describes when
needed, and runs every notebook with it: papermill injects the profile's name (a file's path for
a profile outside `params/`, and the report folder when it is not `reports/`) into each notebook's
`parameters` cell, and the notebook loads the profile itself (`open_section`), so a notebook
opened in JupyterLab reads the same values. Unknown keys and wrong types stop the run
before any notebook starts, naming the key, whatever the entry point (command line, runner,
notebook).

A profile may start with `extends: <profile>` and list only what differs; sections are merged
key by key:

```yaml
extends: default
description: the default twin, one epoch
classification: {epochs: 1}
```

Paths are relative to the repository root; `thesis-data/...` is resolved inside the thesis's
published assets (`$HANDOVER_THESIS_DATA`, default `../shared/thesis-data`, else
`data/thesis-assets` after `make thesis-assets`).

Profiles shipped: `default` (the twin, laptop-sized: the first `make figures` in about 20 minutes
on 2 cores), `ci` (tiny: every notebook in a few minutes, run by `.ci/run`), `thesis` (the thesis's
scale and hyper-parameters, for a GPU), `thesis-assets` (the real published assets).

A notebook re-runs when a value it reads changes: the runner looks for each top-level key
(`seed`, `clustering`, `classification`, `study_dir`, ...) in the notebook's code, so changing
`classification.epochs` re-runs the classification and object-impact notebooks only.

The tables below are generated from the schema (`make params-doc`); a test keeps them in step.

"""

if __name__ == "__main__":
    target = Path(__file__).resolve().parent.parent / "params" / "README.md"
    target.write_text(INTRO + schema_markdown())
    print(f"wrote {target}")
