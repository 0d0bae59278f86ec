"""What-if studies: ``drakeiso study STUDY.yaml --out DIR`` (grid or seeded random sample of
model parameters × ground motions × scale factors × LDM/SDM, on Dask, resumable).

drakeiso.study.spec: the study file and its expansion into checked cases;
drakeiso.study.run: one case, the Parquet store, the Dask loop; drakeiso.study.plots.
Importing this package is cheap (the CLI imports it to register the sub-command)."""


def register(sub):
    from drakeiso.study.cli import register as _register

    _register(sub)
