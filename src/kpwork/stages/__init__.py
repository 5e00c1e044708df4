"""One module per notebook: the stage glue (setup from params, studies, tables, figures, metric
assembly) that notebook ``notebooks/NN_<name>.py`` calls, in ``kpwork.stages.<name>``.

A stage module may import the library (every other ``kpwork`` module) and nothing imports a
stage module except its notebook, its tests and the experiment scripts of its findings
(``docs/design.md``, "Layout").
"""
