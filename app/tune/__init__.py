"""Tuning the attention function from recordings (issue 14): ``otelo tune``, the console's
Tuning tab and ``/api/tune``.

- :mod:`app.tune.space`: the tuned fields and their ranges;
- :mod:`app.tune.recordings`: how a recording is re-run (closed or open loop);
- :mod:`app.tune.objective`: the parts a trial scores, the objectives;
- :mod:`app.tune.trial`: one recording under one set (what a worker runs);
- :mod:`app.tune.executor`: serial, local processes or Dask;
- :mod:`app.tune.study`: Optuna's ask/tell, the study file, determinism;
- :mod:`app.tune.plots`: the figures;
- :mod:`app.tune.cli`: ``otelo tune``;
- :mod:`app.tune.service`: studies in the background for the console and the API.
"""

STUDIES_FOLDER = "studies"
"""The sub-folder of a recordings folder that holds study files: the console's
(:mod:`app.tune.service`) and ``otelo tune``'s without ``--study`` (:mod:`app.tune.cli`)."""
